//! The topology of a scene's mesh: edge sharing, winding, connected components and
//! signed volumes. It depends on the scene alone, so callers that analyse several
//! views of one scene compute it once ([`MeshTopology::of`]) and pass it to
//! [`super::view`]'s per-view pass.

use crate::scene::Scene;
use glam::DVec3;

/// Edge and component counts of a mesh, vertices welded by exact position.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshTopology {
    /// Distinct undirected edges of the non-degenerate triangles.
    pub edges: usize,
    /// Edges used by one triangle only.
    pub boundary: usize,
    /// Edges used by more than two triangles.
    pub non_manifold: usize,
    /// Shared edges used twice in the same direction.
    pub inconsistent: usize,
    /// Triangles with two vertices at the same position (after welding).
    pub degenerate: usize,
    /// Signed volume (f64, about the bounds' centre), positive when the right-handed
    /// normals point outwards.
    pub volume: f64,
    /// Connected components (triangles joined by shared vertices, welded).
    pub components: usize,
    /// Components whose signed volume is not positive.
    pub inward_components: usize,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let g = parent[parent[i as usize] as usize];
        parent[i as usize] = g;
        i = g;
    }
    i
}

impl MeshTopology {
    /// Edge sharing, winding, components and volumes of `scene`, with vertices welded by
    /// exact position (OBJ files split vertices at normal and texture seams; the
    /// geometry is what matters here). O(n log n): one sort of the vertex positions, one
    /// of the edges.
    pub fn of(scene: &Scene) -> MeshTopology {
        let n = scene.positions.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let key = |i: u32| scene.positions[i as usize].map(f32::to_bits);
        order.sort_unstable_by_key(|&i| key(i));
        let mut weld = vec![0u32; n];
        let mut rep = 0u32;
        for (k, &i) in order.iter().enumerate() {
            if k == 0 || key(i) != key(order[k - 1]) {
                rep = i;
            }
            weld[i as usize] = rep;
        }
        // (low, high, forward?) per directed edge.
        let mut edges: Vec<(u32, u32, bool)> = Vec::with_capacity(scene.indices.len() * 3);
        let mut degenerate = 0;
        let c = scene.bounds.center().as_dvec3();
        let mut volume = 0.0f64;
        // Components: union-find over the welded vertices of the non-degenerate triangles.
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let mut tri_volume: Vec<(u32, f64)> = Vec::with_capacity(scene.indices.len());
        for f in &scene.indices {
            let v = f.map(|i| weld[i as usize]);
            if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
                degenerate += 1;
                continue;
            }
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b), a < b));
            }
            for k in 1..3 {
                let (ra, rb) = (find(&mut parent, v[0]), find(&mut parent, v[k]));
                if ra != rb {
                    parent[ra.max(rb) as usize] = ra.min(rb);
                }
            }
            let p = f.map(|i| DVec3::from_array(scene.positions[i as usize].map(|x| x as f64)) - c);
            let tv = p[0].dot(p[1].cross(p[2])) / 6.0;
            volume += tv;
            tri_volume.push((v[0], tv));
        }
        let mut comp_volume: std::collections::HashMap<u32, f64> = std::collections::HashMap::new();
        for (v, tv) in tri_volume {
            *comp_volume.entry(find(&mut parent, v)).or_insert(0.0) += tv;
        }
        let components = comp_volume.len();
        // not `v <= 0.0`: a component of NaN volume counts as inward too
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let inward_components = comp_volume.values().filter(|&&v| !(v > 0.0)).count();
        edges.sort_unstable();
        let (mut boundary, mut non_manifold, mut inconsistent, mut unique) = (0, 0, 0, 0);
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
                j += 1;
            }
            unique += 1;
            match j - i {
                1 => boundary += 1,
                2 => {
                    if edges[i].2 == edges[i + 1].2 {
                        inconsistent += 1;
                    }
                }
                _ => non_manifold += 1,
            }
            i = j;
        }
        MeshTopology {
            edges: unique,
            boundary,
            non_manifold,
            inconsistent,
            degenerate,
            volume,
            components,
            inward_components,
        }
    }

    /// Every undirected edge is shared by exactly two triangles.
    pub fn closed(&self) -> bool {
        self.boundary == 0 && self.non_manifold == 0 && self.edges > 0
    }

    /// Every edge shared by two triangles is used in opposite directions by them.
    pub fn consistent(&self) -> bool {
        self.inconsistent == 0
    }

    /// Closed, consistently wound, positive total volume and no component of volume
    /// <= 0: the right-handed normals point outwards everywhere, so from an eye outside
    /// the mesh every back face is hidden behind a front face.
    pub fn outward(&self) -> bool {
        self.closed() && self.consistent() && self.volume > 0.0 && self.inward_components == 0
    }
}

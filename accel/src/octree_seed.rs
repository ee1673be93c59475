//! The linear octree of the seed study (Sans & Carmona 2016, its Algorithms 1 and 2),
//! kept faithful so it can be measured as its own row (`octree-seed`).
//!
//! Build: the root box (the scene's bounding box) is split into octant cells
//! recursively; a triangle goes into every cell its bounds overlap. The pointer tree is
//! flattened breadth-first into [`FlatTree::nodes`] as the seed lays out its cells:
//! - INTERNAL: `first` = its first child, `count` = number of non-empty children,
//!   stored contiguously (in octant order, octant in the tag bits);
//! - LEAF: `first` = index of its first TRIANGLE cell, `count` = its triangles;
//! - TRIANGLE: `first` = triangle id, `count` = 1, box = the leaf's box. A leaf's
//!   TRIANGLE cells are appended to the array when the leaf is laid out.
//!
//! `prims` stays empty. Boxes are the octant cells themselves (not shrunk).
//!
//! Traversal (Algorithm 2): an explicit stack of (node, next child), the root pushed
//! without a box test; an INTERNAL node on top hands out its children in array order,
//! a child is pushed when the ray meets its box before the closest hit so far; a LEAF
//! on top tests all its triangles and is popped.
//!
//! Where this differs from the paper, and why:
//! - Its Algorithm 1 reserves a node's children contiguously and then recurses into
//!   them, so grandchildren end up depth-first; its text says the array is filled
//!   breadth-first, which is what we do (iteratively). The traversal does not care.
//! - The paper stops at a depth or a triangle count; the shared builder also refuses
//!   splits that only duplicate references (see [`SubdivisionParams`]), so coincident
//!   or huge overlapping triangles cannot blow the tree up.
//! - Its pruning is `t_entry < dist`; ours is [`ray_box`] with `t_max` = closest hit
//!   (entry <= hit, exit enlarged for rounding), so ties and rounding never lose the
//!   hit brute force finds.

use crate::geom::Triangles;
use crate::intersect::{
    prune_t, ray_box, Hit, Isect, MollerTrumbore, Ray, TriangleTest, Watertight,
};
use crate::layout::{FlatTree, Node, NodeKind, Promises};
use crate::octree_build::{build_pointer_octree, Content, SubdivisionParams, OCTREE_DEPTH_LIMIT};
use crate::stats::BuildStats;
use crate::structure::{Accel, StructureKind};
use std::collections::VecDeque;

/// Stack entries the traversal needs for a tree whose deepest leaf is at `max_depth`:
/// the path root..leaf (`max_depth + 1`), plus one spare as in the seed's MAXDEPTH.
pub const fn seed_stack_size(max_depth: u32) -> u32 {
    max_depth + 2
}

/// The CPU traversal's fixed stack, enough for any tree the builder makes.
pub const STACK_SIZE: usize = seed_stack_size(OCTREE_DEPTH_LIMIT) as usize;

/// Build parameters of the seed octree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OctreeSeedParams {
    /// Deepest leaf level (root = 0); clamped to [`OCTREE_DEPTH_LIMIT`].
    pub max_depth: u32,
    /// Nodes with this many triangles or fewer become leaves.
    pub max_leaf_tris: u32,
    /// Refuse a split whose children hold more than this many times the node's
    /// triangles (see [`SubdivisionParams::max_ref_growth`]).
    pub max_ref_growth: f32,
}

impl Default for OctreeSeedParams {
    fn default() -> Self {
        OctreeSeedParams {
            max_depth: 8,
            max_leaf_tris: 16,
            max_ref_growth: 2.0,
        }
    }
}

pub struct OctreeSeed {
    tree: FlatTree,
    stats: BuildStats,
    max_depth: u32,
}

impl OctreeSeed {
    /// What [`FlatTree::validate`] may check on this structure.
    pub const PROMISES: Promises = Promises {
        children_inside_parent: true,
        leaf_box_bounds_triangles: true,
    };

    pub fn build(tris: &Triangles) -> OctreeSeed {
        Self::build_with(tris, &OctreeSeedParams::default())
    }

    pub fn build_with(tris: &Triangles, params: &OctreeSeedParams) -> OctreeSeed {
        let t0 = std::time::Instant::now();
        let sub = SubdivisionParams {
            max_depth: params.max_depth,
            max_leaf_tris: params.max_leaf_tris,
            max_ref_growth: params.max_ref_growth,
            shrink: false,
        };
        let pt = build_pointer_octree(tris, &sub);
        let mut tree = FlatTree::default();
        if pt.arena.is_empty() {
            // Empty scene: one empty leaf, so the GPU always has a root to read.
            tree.nodes.push(Node::new(
                &crate::geom::Aabb::EMPTY,
                NodeKind::Leaf,
                1,
                0,
                0,
            ));
        } else {
            tree.nodes.reserve(pt.arena.len() + pt.references);
            tree.nodes.push(Node::default());
            // (pointer node, its slot in `nodes`), in breadth-first order
            let mut queue = VecDeque::from([(0usize, 0usize)]);
            while let Some((pi, slot)) = queue.pop_front() {
                let pn = &pt.arena[pi];
                let first = tree.nodes.len() as u32;
                tree.nodes[slot] = match &pn.content {
                    Content::Leaf(ids) => {
                        for &id in ids {
                            tree.nodes
                                .push(Node::new(&pn.bounds, NodeKind::Triangle, id, 1, 0));
                        }
                        Node::new(
                            &pn.bounds,
                            NodeKind::Leaf,
                            first,
                            ids.len() as u32,
                            pn.octant,
                        )
                    }
                    Content::Internal { first: c0, count } => {
                        for c in *c0..*c0 + *count {
                            queue.push_back((c as usize, tree.nodes.len()));
                            tree.nodes.push(Node::default());
                        }
                        Node::new(&pn.bounds, NodeKind::Internal, first, *count, pn.octant)
                    }
                };
            }
        }
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let stats = BuildStats::from_tree(&tree, build_ms);
        OctreeSeed {
            tree,
            stats,
            max_depth: pt.max_depth,
        }
    }

    /// Depth of the deepest leaf (root = 0).
    pub fn max_depth(&self) -> u32 {
        self.max_depth
    }

    /// Traversal stack entries needed for this tree (the GPU's MAXDEPTH).
    pub fn stack_size(&self) -> u32 {
        seed_stack_size(self.max_depth)
    }

    pub fn tree(&self) -> &FlatTree {
        &self.tree
    }
}

/// Algorithm 2 of the seed over the flat cells (see the module comment). `nodes` must
/// come from [`OctreeSeed`] (depth at most [`OCTREE_DEPTH_LIMIT`], which sizes the stack).
pub fn intersect_seed(nodes: &[Node], tris: &Triangles, ray: &Ray) -> Hit {
    intersect_seed_with::<MollerTrumbore>(nodes, tris, ray)
}

/// [`intersect_seed`] with the chosen triangle test.
pub fn intersect_seed_with<T: TriangleTest>(nodes: &[Node], tris: &Triangles, ray: &Ray) -> Hit {
    trace_seed::<T, false>(nodes, tris, ray)
}

/// The traversal of [`intersect_seed`]; with `ANY`, it returns at the first hit in the
/// ray's range (occlusion).
pub fn trace_seed<T: TriangleTest, const ANY: bool>(
    nodes: &[Node],
    tris: &Triangles,
    ray: &Ray,
) -> Hit {
    let test = T::for_ray(ray);
    let mut best = Hit::start(ray);
    if nodes.is_empty() {
        return Hit::NONE;
    }
    // (node, next child to hand out)
    let mut stack = [(0u32, 0u32); STACK_SIZE];
    let mut top = 1usize;
    while top > 0 {
        let (index, next) = stack[top - 1];
        let node = &nodes[index as usize];
        let (first, count) = (node.first, node.count());
        if next >= count {
            top -= 1;
        } else if node.kind() == NodeKind::Leaf {
            for cell in &nodes[first as usize..(first + count) as usize] {
                test.test(tris, cell.first, ray, &mut best);
                if ANY && best.is_hit() {
                    return best;
                }
            }
            top -= 1;
        } else {
            let c = first + next;
            stack[top - 1].1 = next + 1;
            let child = &nodes[c as usize];
            if ray_box(ray, child.bmin(), child.bmax(), prune_t(best.t)).is_some() {
                stack[top] = (c, 0);
                top += 1;
            }
        }
    }
    best.or_none()
}

impl Accel for OctreeSeed {
    fn kind(&self) -> StructureKind {
        StructureKind::OctreeSeed
    }
    fn intersect_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        match isect {
            Isect::MollerTrumbore => {
                intersect_seed_with::<MollerTrumbore>(&self.tree.nodes, tris, ray)
            }
            Isect::Watertight => intersect_seed_with::<Watertight>(&self.tree.nodes, tris, ray),
        }
    }
    fn any_hit_with(&self, tris: &Triangles, ray: &Ray, isect: Isect) -> Hit {
        let nodes = &self.tree.nodes;
        match isect {
            Isect::MollerTrumbore => trace_seed::<MollerTrumbore, true>(nodes, tris, ray),
            Isect::Watertight => trace_seed::<Watertight, true>(nodes, tris, ray),
        }
    }
    fn flat(&self) -> Option<&FlatTree> {
        Some(&self.tree)
    }
    fn stats(&self) -> &BuildStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::*;
    use glam::Vec3;

    fn build_checked(tris: &Triangles, p: &OctreeSeedParams) -> OctreeSeed {
        let o = OctreeSeed::build_with(tris, p);
        o.tree
            .validate(tris.len(), |i| tris.bounds_of(i), OctreeSeed::PROMISES)
            .unwrap();
        check_layout(&o);
        o
    }

    /// Seed-specific layout facts beyond validate(): TRIANGLE cells carry the leaf box,
    /// children are in octant order with distinct octants, the depth is as recorded.
    fn check_layout(o: &OctreeSeed) {
        let nodes = &o.tree.nodes;
        assert!(o.tree.prims.is_empty());
        let mut stack = vec![(0usize, 0u32)];
        let mut deepest = 0;
        while let Some((i, d)) = stack.pop() {
            let n = &nodes[i];
            let r = n.first as usize..(n.first + n.count()) as usize;
            match n.kind() {
                NodeKind::Internal => {
                    assert!(n.count() <= 8);
                    for w in nodes[r.clone()].windows(2) {
                        assert!(w[0].tag() < w[1].tag());
                    }
                    stack.extend(r.map(|c| (c, d + 1)));
                }
                NodeKind::Leaf => {
                    deepest = deepest.max(d);
                    for c in &nodes[r] {
                        assert_eq!(c.kind(), NodeKind::Triangle);
                        assert_eq!(c.count(), 1);
                        assert_eq!((c.min, c.max), (n.min, n.max));
                    }
                }
                NodeKind::Triangle => unreachable!(),
            }
        }
        if nodes.len() > 1 {
            assert_eq!(deepest, o.max_depth());
        }
        assert!(o.stack_size() as usize <= STACK_SIZE);
    }

    #[test]
    fn sphere_and_clutter_match_brute_force() {
        let tris = concat(
            &uv_sphere(Vec3::new(0.5, 0.4, 0.5), 0.35, 24, 48, Quads::Acb),
            &random_tris(600, 0.03, 1),
        );
        let o = build_checked(&tris, &OctreeSeedParams::default());
        assert!(o.max_depth() >= 3, "depth {}", o.max_depth());
        let rays = test_rays(&tris, 4000, 2);
        let hits = assert_matches_brute(&tris, &rays, |r| o.intersect(&tris, r));
        assert!(hits > 1000, "only {hits} hits");
        // other parameters, including a deep tree with tiny leaves
        for p in [
            OctreeSeedParams {
                max_depth: 3,
                max_leaf_tris: 4,
                ..Default::default()
            },
            OctreeSeedParams {
                max_depth: 20,
                max_leaf_tris: 1,
                max_ref_growth: 8.0,
            },
        ] {
            let o = build_checked(&tris, &p);
            assert_matches_brute(&tris, &rays[..1000], |r| o.intersect(&tris, r));
        }
    }

    /// Coincident triangles at equal distance: ties resolve to the lowest id.
    #[test]
    fn ties_resolve_by_id() {
        let tris = concat(&tie_grid(), &random_tris(200, 0.05, 20));
        let o = build_checked(
            &tris,
            &OctreeSeedParams {
                max_leaf_tris: 2,
                ..Default::default()
            },
        );
        assert_matches_brute(&tris, &test_rays(&tris, 2000, 21), |r| {
            o.intersect(&tris, r)
        });
    }

    #[test]
    fn degenerate_scenes() {
        // empty
        let empty = Triangles::default();
        let o = build_checked(&empty, &OctreeSeedParams::default());
        assert_eq!(o.tree.nodes.len(), 1);
        assert_eq!(
            o.intersect(&empty, &Ray::new(Vec3::ZERO, Vec3::X)),
            Hit::NONE
        );
        // single triangle
        let one = crate::test_util::one_triangle();
        let o = build_checked(&one, &OctreeSeedParams::default());
        assert_matches_brute(&one, &test_rays(&one, 400, 3), |r| o.intersect(&one, r));
        // 1000 copies of one triangle, alone and among others
        let copies = Triangles {
            v: one.v.iter().cycle().take(3000).copied().collect(),
        };
        let o = build_checked(&copies, &OctreeSeedParams::default());
        assert!(o.tree.nodes.len() < 2000, "{} nodes", o.tree.nodes.len());
        assert_matches_brute(&copies, &test_rays(&copies, 200, 4), |r| {
            o.intersect(&copies, r)
        });
        let mixed = concat(&copies, &random_tris(300, 0.05, 5));
        let o = build_checked(&mixed, &OctreeSeedParams::default());
        assert!(o.stats().references < 20 * mixed.len());
        assert_matches_brute(&mixed, &test_rays(&mixed, 400, 6), |r| {
            o.intersect(&mixed, r)
        });
        // all triangles at one point (zero area, zero extent)
        let point = Triangles {
            v: vec![[0.25, 0.5, 0.75, 0.0]; 300],
        };
        let o = build_checked(&point, &OctreeSeedParams::default());
        assert_matches_brute(&point, &test_rays(&point, 200, 7), |r| {
            o.intersect(&point, r)
        });
        // a flat scene (zero extent on one axis)
        let mut flat = random_tris(500, 0.05, 8);
        for p in flat.v.iter_mut() {
            p[1] = 0.5;
        }
        let o = build_checked(&flat, &OctreeSeedParams::default());
        assert!(o.stats().references < 4 * flat.len());
        assert_matches_brute(&flat, &test_rays(&flat, 400, 9), |r| o.intersect(&flat, r));
    }

    #[test]
    fn far_from_origin() {
        let tris = uv_sphere(Vec3::splat(1.0e6), 3.0, 16, 32, Quads::Acb);
        let o = build_checked(
            &tris,
            &OctreeSeedParams {
                max_depth: 16,
                ..Default::default()
            },
        );
        let hits = assert_matches_brute(&tris, &test_rays(&tris, 2000, 10), |r| {
            o.intersect(&tris, r)
        });
        assert!(hits > 300);
    }

    #[test]
    fn million_triangles() {
        let tris = random_tris(1_000_000, 0.002, 11);
        let o = build_checked(&tris, &OctreeSeedParams::default());
        println!("{} 1e6 random triangles: {:?}", o.kind().name(), o.stats());
        assert_matches_brute(&tris, &test_rays(&tris, 12, 12), |r| o.intersect(&tris, r));
    }

    #[test]
    fn wired_into_structure_build() {
        let tris = uv_sphere(Vec3::ZERO, 1.0, 8, 16, Quads::Acb);
        let a = crate::registry::build(StructureKind::OctreeSeed, &tris);
        assert_eq!(a.kind(), StructureKind::OctreeSeed);
        a.flat()
            .unwrap()
            .validate(tris.len(), |i| tris.bounds_of(i), OctreeSeed::PROMISES)
            .unwrap();
        assert_matches_brute(&tris, &test_rays(&tris, 400, 13), |r| a.intersect(&tris, r));
    }

    /// Build statistics on a ~100k-triangle mesh (run with --nocapture to see them).
    #[test]
    fn stats_on_100k_mesh() {
        let tris = concat(
            &uv_sphere(Vec3::splat(0.5), 0.4, 200, 200, Quads::Acb),
            &random_tris(20_000, 0.004, 14),
        );
        let o = build_checked(&tris, &OctreeSeedParams::default());
        let s = o.stats();
        println!(
            "octree-seed {} tris: {} nodes, {} leaves, {} TRIANGLE cells, max depth {}, mean leaf depth {:.2}, {:.1} tris/leaf, {} bytes, sah {:.1}, build {:.1} ms",
            tris.len(),
            s.nodes,
            s.leaves,
            s.references,
            o.max_depth(),
            s.mean_leaf_depth,
            s.mean_prims_per_leaf,
            s.bytes,
            s.sah_cost,
            s.build_ms
        );
        assert_eq!(s.max_leaf_depth, o.max_depth());
        assert_matches_brute(&tris, &test_rays(&tris, 200, 15), |r| o.intersect(&tris, r));
    }
}

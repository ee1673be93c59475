//! Scene analysis: what a scene and view need, measured in one pass over the
//! triangles, and the stage plan derived from it.
//!
//! [`SceneAnalysis::of`] costs O(n log n) for n triangles (a sort of the edges and one of
//! the vertex positions, for the topology; a sort of the projected sizes, for the
//! percentiles) plus the work of a coarse coverage grid (at most 128 x 128 cells, see
//! [`COVERAGE_GRID`]): each triangle tests the cell centres inside its screen bounding
//! box. [`StagePlan::from`] turns the analysis into per-stage decisions, each with its
//! reason; the renderers read it through `Method::prepare_with` and
//! `Renderer::set_plan` (see [`crate::plan`], which also says what each renderer leaves
//! out and why every decision keeps the result bit for bit).
//!
//! The decisions that change what a renderer computes are conservative where f32
//! rounding could matter: a triangle counts as inside (or outside) a frustum plane only
//! when each vertex is beyond it by more than [`CLIP_MARGIN`] times the magnitude of the
//! terms of its clip coordinates (so a GPU that rounds the transform differently, with
//! or without fused multiply-adds, classifies it the same way), and culling needs the
//! whole scene beyond the near plane as well as a closed, consistently wound mesh whose
//! every connected component has positive volume.

use crate::camera::Camera;
use crate::scene::Scene;
use glam::{DVec3, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// The frustum planes in the order of [`SceneAnalysis::planes_crossed`].
pub const PLANES: [&str; 6] = ["near", "far", "left", "right", "bottom", "top"];

/// Side of the square bins of the tiled rasterizer, in pixels (the size the size
/// distribution compares against).
pub const BIN_SIZE: u32 = 128;

/// Largest side of the coarse coverage grid, in cells. The grid has the image's aspect
/// ratio; each cell is sampled at its centre.
pub const COVERAGE_GRID: u32 = 128;

/// Below this many triangles no acceleration structure is needed: brute force (every
/// triangle per ray) renders as fast as the best structure. Measured with
/// `cargo run --release -p bench --example structure_threshold` (render time, both
/// views, spheres of 8..120 triangles and the Cornell box): on lavapipe / 2 cores at
/// 320x180, brute force took 0.80-1.22x (CPU) and 0.96-1.39x (GPU kernels) the best
/// structure's time at 8 triangles, but 1.2-2.4x at 24, 2.1x at the Cornell box's 32
/// (base view; parity in zoom50) and 2-10x from 48 on; the H100 report has the same
/// picture (Cornell base, 1920x1080: gpu-cast:brute 0.188 ms, gpu-cast:kdtree 0.084 ms).
/// Rays that miss the scene's bounds cost one box test with a structure and every
/// triangle without one, so the crossover is low.
pub const STRUCTURE_THRESHOLD: usize = 16;

/// Relative rounding bound of the frustum classification: a vertex is inside (outside)
/// plane `k` only when its signed distance exceeds (is below minus) `CLIP_MARGIN` times
/// the sum of the magnitudes of the products that make up that distance
/// (`|M| * |(p, 1)|`, the bound of any f32 evaluation order is about 5e-7 of it; this is
/// twenty times that).
pub const CLIP_MARGIN: f32 = 1e-5;

/// Distribution of the screen-space bounding-box areas (pixels, clamped to the image)
/// of the triangles wholly in front of the near plane and not wholly outside the
/// frustum.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SizeStats {
    /// How many triangles the distribution covers.
    pub count: usize,
    pub min: f64,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
    /// Triangles whose bounding box is wider or taller than a `BIN_SIZE` bin, so they
    /// cannot fit one bin whatever its alignment.
    pub larger_than_bin: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SceneAnalysis {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub triangles: usize,
    /// Triangles with two vertices at the same position (after welding): no edges.
    pub degenerate: usize,
    /// Every undirected edge (vertices welded by exact position) is shared by exactly two
    /// triangles.
    pub closed: bool,
    /// Edges used by one triangle only.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Every edge shared by two triangles is used in opposite directions by them.
    pub consistent_winding: bool,
    /// Shared edges used twice in the same direction.
    pub inconsistent_edges: usize,
    /// Signed volume (f64, about the bounds' centre), positive when the right-handed
    /// normals `(b - a) x (c - a)` point outwards. Meaningful for closed meshes only.
    pub signed_volume: f64,
    /// closed && consistent_winding && every component's signed volume > 0 (a single
    /// inward-wound component, e.g. an inverted box beside a larger outward one, would
    /// show its back faces to an outside eye).
    pub outward: bool,
    /// Per plane of [`PLANES`]: triangles with vertices on both sides of it (in clip
    /// space of `camera.clip_transform()`), not counting triangles wholly outside some plane
    /// (those are rejected before any clipping).
    pub planes_crossed: [usize; 6],
    /// Triangles wholly outside at least one frustum plane.
    pub outside: usize,
    /// Triangles inside every plane (no clipping, no rejection needed).
    pub inside: usize,
    /// Triangles a renderer might have to clip: not beyond one frustum plane with every
    /// vertex by more than the rounding bound ([`CLIP_MARGIN`]), and not inside all six
    /// by more than it (they cross a plane, or a vertex lies within rounding of one).
    /// Zero exactly when the clipper can be left out on any device.
    #[serde(default)]
    pub clip_risk: usize,
    /// Triangles inside all six planes by more than the rounding bound: they need no
    /// frustum test at all.
    #[serde(default)]
    pub robust_inside: usize,
    /// Triangles with a vertex in front of the near plane, behind the eye or within
    /// rounding of the near plane. Zero means every point of the scene lies beyond the
    /// near plane: nothing is clipped there and the eye is outside every closed
    /// component (a closed surface around the eye would reach behind it).
    #[serde(default)]
    pub near_touching: usize,
    /// Connected components (triangles joined by shared edges, vertices welded).
    #[serde(default)]
    pub components: usize,
    /// Components whose signed volume is not positive (wound inward, or open).
    #[serde(default)]
    pub inward_components: usize,
    pub sizes: SizeStats,
    /// Fraction of the image covered by at least one triangle, estimated on the coarse
    /// grid from the triangles wholly in front of the near plane (those crossing it are
    /// left out, so it is a lower bound when `planes_crossed[0] > 0`).
    pub coverage: f64,
    /// `coverage * width * height`.
    pub covered_pixels: f64,
    /// Mean number of visible-side triangles over each covered grid cell centre: all
    /// triangles for open or two-sided meshes, front-facing ones for outward closed
    /// meshes (what a rasterizer without early-z would shade per pixel).
    pub depth_complexity: f64,
}

impl SceneAnalysis {
    pub fn of(scene: &Scene, camera: &Camera) -> SceneAnalysis {
        let topo = topology(scene);
        let closed = topo.boundary == 0 && topo.non_manifold == 0 && topo.edges > 0;
        let consistent = topo.inconsistent == 0;
        let outward = closed && consistent && topo.volume > 0.0 && topo.inward_components == 0;

        // The rasterizers' own transform (camera::ClipTransform): eye-relative vertices.
        let ct = camera.clip_transform();
        let vp = ct.m;
        let vp_abs = glam::Mat4::from_cols(
            vp.x_axis.abs(),
            vp.y_axis.abs(),
            vp.z_axis.abs(),
            vp.w_axis.abs(),
        );
        let (mut clip_risk, mut robust_inside, mut near_touching) = (0usize, 0usize, 0usize);
        let (w, h) = (camera.width, camera.height);
        let (gw, gh) = grid_dims(w, h);
        let mut cell_count = vec![0u32; (gw * gh) as usize];
        let mut planes_crossed = [0usize; 6];
        let (mut outside, mut inside) = (0usize, 0usize);
        let mut sizes: Vec<f64> = Vec::with_capacity(scene.indices.len());
        let mut larger_than_bin = 0usize;
        for f in &scene.indices {
            let p = f.map(|i| Vec3::from_array(scene.positions[i as usize]) - ct.eye);
            let clip = p.map(|v| vp * v.extend(1.0));
            let d = clip.map(plane_distances);
            // The rounding-aware classification (see CLIP_MARGIN).
            let m = p.map(|v| plane_margins(vp_abs * v.abs().extend(1.0)));
            let vin = |i: usize, k: usize| d[i][k] > m[i][k];
            let vout = |i: usize, k: usize| d[i][k] < -m[i][k];
            if !(0..3).all(|i| vin(i, 0)) {
                near_touching += 1;
            }
            if !(0..6).any(|k| (0..3).all(|i| vout(i, k))) {
                if (0..6).all(|k| (0..3).all(|i| vin(i, k))) {
                    robust_inside += 1;
                } else {
                    clip_risk += 1;
                }
            }
            let mut out = false;
            let mut crossed = [false; 6];
            let mut all_in = true;
            for k in 0..6 {
                let neg = d.iter().filter(|dd| dd[k] < 0.0).count();
                let pos = d.iter().filter(|dd| dd[k] > 0.0).count();
                if neg == 3 {
                    out = true;
                }
                if neg > 0 {
                    all_in = false;
                }
                crossed[k] = neg > 0 && pos > 0;
            }
            if out {
                outside += 1;
                continue;
            }
            if all_in {
                inside += 1;
            }
            for k in 0..6 {
                planes_crossed[k] += crossed[k] as usize;
            }
            // Only triangles wholly in front of the near plane project without clipping.
            if d.iter().any(|dd| dd[0] < 0.0) || clip.iter().any(|c| c.w <= 0.0) {
                continue;
            }
            // Pixel coordinates: x right, y down, as the rasterizers use them.
            let s = clip.map(|c| {
                [
                    ((c.x / c.w) as f64 + 1.0) * 0.5 * w as f64,
                    (1.0 - (c.y / c.w) as f64) * 0.5 * h as f64,
                ]
            });
            let x0 = s
                .iter()
                .map(|q| q[0])
                .fold(f64::INFINITY, f64::min)
                .max(0.0);
            let x1 = s
                .iter()
                .map(|q| q[0])
                .fold(f64::NEG_INFINITY, f64::max)
                .min(w as f64);
            let y0 = s
                .iter()
                .map(|q| q[1])
                .fold(f64::INFINITY, f64::min)
                .max(0.0);
            let y1 = s
                .iter()
                .map(|q| q[1])
                .fold(f64::NEG_INFINITY, f64::max)
                .min(h as f64);
            let (bw, bh) = ((x1 - x0).max(0.0), (y1 - y0).max(0.0));
            sizes.push(bw * bh);
            if bw > BIN_SIZE as f64 || bh > BIN_SIZE as f64 {
                larger_than_bin += 1;
            }
            let visible = if outward {
                (p[1] - p[0]).cross(p[2] - p[0]).dot(camera.eye - p[0]) > 0.0
            } else {
                true
            };
            if visible {
                mark_cells(&s, [x0, x1, y0, y1], w, h, gw, gh, &mut cell_count);
            }
        }
        sizes.sort_by(|a, b| a.total_cmp(b));
        let pct = |q: f64| -> f64 {
            if sizes.is_empty() {
                0.0
            } else {
                sizes[((sizes.len() - 1) as f64 * q).round() as usize]
            }
        };
        let size_stats = SizeStats {
            count: sizes.len(),
            min: pct(0.0),
            median: pct(0.5),
            p90: pct(0.9),
            max: pct(1.0),
            larger_than_bin,
        };
        let covered = cell_count.iter().filter(|&&c| c > 0).count();
        let layers: u64 = cell_count.iter().map(|&c| c as u64).sum();
        let coverage = covered as f64 / cell_count.len() as f64;
        SceneAnalysis {
            scene: scene.name.clone(),
            width: w,
            height: h,
            triangles: scene.indices.len(),
            degenerate: topo.degenerate,
            closed,
            boundary_edges: topo.boundary,
            non_manifold_edges: topo.non_manifold,
            consistent_winding: consistent,
            inconsistent_edges: topo.inconsistent,
            signed_volume: topo.volume,
            outward,
            planes_crossed,
            outside,
            inside,
            clip_risk,
            robust_inside,
            near_touching,
            components: topo.components,
            inward_components: topo.inward_components,
            sizes: size_stats,
            coverage,
            covered_pixels: coverage * w as f64 * h as f64,
            depth_complexity: if covered > 0 {
                layers as f64 / covered as f64
            } else {
                0.0
            },
        }
    }

    /// The analysis as one JSON object.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("an analysis serialises")
    }

    /// Whether any triangle crosses any frustum plane.
    pub fn crosses_any_plane(&self) -> bool {
        self.planes_crossed.iter().any(|&c| c > 0)
    }

    /// Names of the planes crossed, e.g. `near,left`.
    pub fn crossed_plane_names(&self) -> String {
        let v: Vec<&str> = PLANES
            .iter()
            .zip(self.planes_crossed)
            .filter(|(_, c)| *c > 0)
            .map(|(n, _)| *n)
            .collect();
        if v.is_empty() {
            "none".into()
        } else {
            v.join(",")
        }
    }

    /// One line for logs and the report.
    pub fn summary(&self) -> String {
        format!(
            "{} {}x{}: {} tris, {}{}{}, crosses {} ({} outside, {} inside, {} to clip with rounding, {} at the near plane), bbox px min/med/p90/max {:.1}/{:.1}/{:.1}/{:.0}, {} > {}px bin, coverage {:.1}%, depth complexity {:.2}",
            self.scene,
            self.width,
            self.height,
            self.triangles,
            if self.closed { "closed" } else { "open" },
            if self.consistent_winding { ", consistent" } else { ", inconsistent" },
            if self.outward { ", outward" } else { "" },
            self.crossed_plane_names(),
            self.outside,
            self.inside,
            self.clip_risk,
            self.near_touching,
            self.sizes.min,
            self.sizes.median,
            self.sizes.p90,
            self.sizes.max,
            self.sizes.larger_than_bin,
            BIN_SIZE,
            self.coverage * 100.0,
            self.depth_complexity,
        )
    }
}

/// Signed distances to the six planes (inside when >= 0), depth in [0, w] (wgpu).
fn plane_distances(c: Vec4) -> [f32; 6] {
    [c.z, c.w - c.z, c.x + c.w, c.w - c.x, c.y + c.w, c.w - c.y]
}

/// Per plane of [`plane_distances`], the rounding margin of a vertex whose products
/// `|M| * |(p, 1)|` are `s` (x, y, z, w rows).
fn plane_margins(s: Vec4) -> [f32; 6] {
    let e = CLIP_MARGIN;
    [
        e * s.z,
        e * (s.w + s.z),
        e * (s.x + s.w),
        e * (s.x + s.w),
        e * (s.y + s.w),
        e * (s.y + s.w),
    ]
}

fn grid_dims(w: u32, h: u32) -> (u32, u32) {
    let m = w.max(h) as f64;
    let scale = (COVERAGE_GRID as f64 / m).min(1.0);
    (
        ((w as f64 * scale).round() as u32).max(1),
        ((h as f64 * scale).round() as u32).max(1),
    )
}

/// Increments the grid cells whose centres lie inside the projected triangle `s`
/// (either winding; points on an edge count).
fn mark_cells(
    s: &[[f64; 2]; 3],
    bbox: [f64; 4],
    w: u32,
    h: u32,
    gw: u32,
    gh: u32,
    cells: &mut [u32],
) {
    let (cw, ch) = (w as f64 / gw as f64, h as f64 / gh as f64);
    let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| {
        (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
    };
    let area = edge(s[0], s[1], s[2][0], s[2][1]);
    if area == 0.0 {
        return;
    }
    // Cell i's centre is at (i + 0.5) * cw.
    let first = |lo: f64, c: f64| ((lo / c - 0.5).ceil().max(0.0)) as u32;
    let last = |hi: f64, c: f64, n: u32| ((hi / c - 0.5).floor().min(n as f64 - 1.0)) as i64;
    let (gx0, gx1) = (first(bbox[0], cw), last(bbox[1], cw, gw));
    let (gy0, gy1) = (first(bbox[2], ch), last(bbox[3], ch, gh));
    for gy in gy0 as i64..=gy1 {
        let y = (gy as f64 + 0.5) * ch;
        for gx in gx0 as i64..=gx1 {
            let x = (gx as f64 + 0.5) * cw;
            let e = [
                edge(s[1], s[2], x, y),
                edge(s[2], s[0], x, y),
                edge(s[0], s[1], x, y),
            ];
            let inside = if area > 0.0 {
                e.iter().all(|&v| v >= 0.0)
            } else {
                e.iter().all(|&v| v <= 0.0)
            };
            if inside {
                cells[(gy as u32 * gw + gx as u32) as usize] += 1;
            }
        }
    }
}

struct Topology {
    edges: usize,
    boundary: usize,
    non_manifold: usize,
    inconsistent: usize,
    degenerate: usize,
    volume: f64,
    components: usize,
    inward_components: usize,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let g = parent[parent[i as usize] as usize];
        parent[i as usize] = g;
        i = g;
    }
    i
}

/// Edge sharing and winding, with vertices welded by exact position (OBJ files split
/// vertices at normal and texture seams; the geometry is what matters here).
fn topology(scene: &Scene) -> Topology {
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
    Topology {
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

/// One decision of a stage plan, with why.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Choice<T> {
    pub value: T,
    pub reason: String,
}

fn choice<T>(value: T, reason: impl Into<String>) -> Choice<T> {
    Choice {
        value,
        reason: reason.into(),
    }
}

/// Which stages a renderer needs for one scene and view, each decision with its reason.
/// Computed once per scene and view (outside any timed loop) and handed to the renderers
/// by `Method::prepare_with` / `Renderer::set_plan`; [`StagePlan::every_stage`] is the
/// plan-off baseline. What each renderer does with it: [`crate::plan`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StagePlan {
    /// False only when no triangle crosses a frustum plane or lies within rounding of
    /// one ([`SceneAnalysis::clip_risk`] is 0): the clipper can be left out.
    pub clip_needed: Choice<bool>,
    /// False only when every triangle lies inside all six planes by more than rounding:
    /// the per-triangle frustum test (outcodes, trivial rejection) can be left out too.
    #[serde(default = "default_frustum_test")]
    pub frustum_test_needed: Choice<bool>,
    /// True only for closed, consistently wound meshes whose every component has
    /// positive volume, with the whole scene beyond the near plane (so the eye is
    /// outside and no clipped front face uncovers a back face).
    pub cull_allowed: Choice<bool>,
    /// False below [`STRUCTURE_THRESHOLD`] triangles.
    pub structure_needed: Choice<bool>,
    /// Suggested bin side (pixels) for the tiled rasterizer; 0 means one bin holds the
    /// whole image, so bin queues can be left out.
    pub bin_size: Choice<u32>,
    /// Suggested fine-raster tile side in pixels.
    pub tile_size: Choice<u32>,
}

fn default_frustum_test() -> Choice<bool> {
    choice(true, "not in this plan (older results)")
}

impl From<&SceneAnalysis> for StagePlan {
    fn from(a: &SceneAnalysis) -> StagePlan {
        let clip_needed = if a.crosses_any_plane() {
            let sides_only = a.planes_crossed[0] == 0 && a.planes_crossed[1] == 0;
            choice(
                true,
                format!(
                    "triangles cross the {} plane(s) ({:?} per near,far,left,right,bottom,top){}",
                    a.crossed_plane_names(),
                    a.planes_crossed,
                    if sides_only {
                        "; side planes only, so a guard-band rasterizer need not clip"
                    } else {
                        ""
                    }
                ),
            )
        } else if a.clip_risk > 0 {
            choice(
                true,
                format!(
                    "no triangle crosses a frustum plane, but {} lie within rounding of one (a device's f32 transform could put a vertex across)",
                    a.clip_risk
                ),
            )
        } else {
            choice(
                false,
                format!(
                    "no triangle crosses a frustum plane ({} inside, {} wholly outside and rejected)",
                    a.inside, a.outside
                ),
            )
        };
        let frustum_test_needed = if clip_needed.value {
            choice(true, "clipping is needed")
        } else if a.robust_inside < a.triangles {
            choice(
                true,
                format!(
                    "{} triangles lie wholly outside a frustum plane and must be rejected",
                    a.triangles - a.robust_inside
                ),
            )
        } else {
            choice(
                false,
                format!(
                    "all {} triangles lie inside every frustum plane by more than rounding",
                    a.triangles
                ),
            )
        };
        let cull_allowed = if a.outward && a.near_touching == 0 {
            choice(
                true,
                "closed, consistently wound, outward mesh wholly beyond the near plane: back faces are hidden",
            )
        } else if a.outward {
            choice(
                false,
                format!(
                    "closed outward mesh, but {} triangles reach the near plane or behind the eye: a clipped front face or an eye inside would show back faces",
                    a.near_touching
                ),
            )
        } else if !a.closed {
            choice(
                false,
                format!(
                    "open mesh ({} boundary, {} non-manifold edges): back faces can be seen",
                    a.boundary_edges, a.non_manifold_edges
                ),
            )
        } else if !a.consistent_winding {
            choice(
                false,
                format!("{} edges wound inconsistently", a.inconsistent_edges),
            )
        } else if a.inward_components > 0 {
            choice(
                false,
                format!(
                    "{} of {} components wound inward (signed volume <= 0)",
                    a.inward_components, a.components
                ),
            )
        } else {
            choice(false, "closed but wound inward (signed volume <= 0)")
        };
        let structure_needed = if a.triangles < STRUCTURE_THRESHOLD {
            choice(
                false,
                format!(
                    "{} triangles < {STRUCTURE_THRESHOLD}: testing all of them per ray is cheap",
                    a.triangles
                ),
            )
        } else {
            choice(
                true,
                format!("{} triangles >= {STRUCTURE_THRESHOLD}", a.triangles),
            )
        };
        let bin_size = if a.width <= BIN_SIZE && a.height <= BIN_SIZE {
            choice(
                0,
                format!("the {}x{} image fits one bin", a.width, a.height),
            )
        } else if a.sizes.p90 <= 256.0 && a.sizes.count >= 1 << 16 {
            choice(
                64,
                format!(
                    "many ({}) small triangles (p90 bbox {:.0} px): smaller bins shorten the queues",
                    a.sizes.count, a.sizes.p90
                ),
            )
        } else {
            choice(
                BIN_SIZE,
                format!(
                    "default; {} triangles larger than a bin",
                    a.sizes.larger_than_bin
                ),
            )
        };
        let tile_size = if a.sizes.median > 1024.0 {
            choice(
                16,
                format!(
                    "large triangles (median bbox {:.0} px): bigger tiles, fewer tile entries",
                    a.sizes.median
                ),
            )
        } else {
            choice(8, format!("default (median bbox {:.1} px)", a.sizes.median))
        };
        StagePlan {
            clip_needed,
            frustum_test_needed,
            cull_allowed,
            structure_needed,
            bin_size,
            tile_size,
        }
    }
}

impl StagePlan {
    /// The plan-off baseline: every stage that is safe without any analysis (clip and
    /// test every triangle against the frustum, cull nothing, build the structure,
    /// default bin and tile sizes).
    pub fn every_stage() -> StagePlan {
        let off = "plan off: every stage";
        StagePlan {
            clip_needed: choice(true, off),
            frustum_test_needed: choice(true, off),
            cull_allowed: choice(false, off),
            structure_needed: choice(true, off),
            bin_size: choice(BIN_SIZE, off),
            tile_size: choice(8, off),
        }
    }

    /// The plan of `scene` seen by `camera` (one analysis pass).
    pub fn of(scene: &Scene, camera: &Camera) -> StagePlan {
        StagePlan::from(&SceneAnalysis::of(scene, camera))
    }

    /// Several lines: each decision and its reason.
    pub fn explain(&self) -> String {
        let yn = |b: bool| if b { "yes" } else { "no" };
        format!(
            "clip: {} ({})\nfrustum test: {} ({})\ncull: {} ({})\nstructure: {} ({})\nbin size: {} ({})\ntile size: {} ({})",
            yn(self.clip_needed.value),
            self.clip_needed.reason,
            yn(self.frustum_test_needed.value),
            self.frustum_test_needed.reason,
            yn(self.cull_allowed.value),
            self.cull_allowed.reason,
            yn(self.structure_needed.value),
            self.structure_needed.reason,
            if self.bin_size.value == 0 {
                "one bin".to_string()
            } else {
                format!("{} px", self.bin_size.value)
            },
            self.bin_size.reason,
            self.tile_size.value,
            self.tile_size.reason,
        )
    }
}

/// One method's fitted cost: `predicted_ms = a + b * triangles + c * covered_pixels`
/// at the model's image size. Every row of the fit has that size, so `a` holds the
/// per-frame cost that scales with the image (ray generation, rays that miss, clearing
/// and resolving the buffers) as well as any fixed overhead; [`CostModel::predict_ms`]
/// scales it by the pixel count when predicting for another size.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MethodCost {
    pub method: String,
    pub gpu: bool,
    pub a: f64,
    pub b: f64,
    pub c: f64,
    /// Rows of the fit.
    pub rows: usize,
    /// R² of log(predicted) against log(measured) over those rows.
    pub r2_log: f64,
    /// Mean of |predicted / measured - 1| over those rows.
    pub mean_abs_rel_err: f64,
}

impl MethodCost {
    /// The prediction at the model's image size.
    pub fn predict_ms(&self, triangles: f64, covered_pixels: f64) -> f64 {
        self.a + self.b * triangles + self.c * covered_pixels
    }
}

/// The cost model `bench fit-cost-model` writes (assets/cost_model.json).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CostModel {
    /// The results file it was fitted from.
    pub source: String,
    /// The machine of those results (GPU adapter; CPU).
    pub gpu_adapter: String,
    pub cpu: String,
    pub width: u32,
    pub height: u32,
    /// How the coefficients were fitted.
    pub fit: String,
    pub methods: Vec<MethodCost>,
    /// Over the (scene, view) pairs of the source: mean and max regret (%) of the
    /// model's pick against the measured fastest, GPU candidates and CPU candidates.
    pub regret_gpu_mean_pct: f64,
    pub regret_gpu_max_pct: f64,
    pub regret_cpu_mean_pct: f64,
    pub regret_cpu_max_pct: f64,
}

/// The model shipped with the crate.
pub const COST_MODEL_JSON: &str = include_str!("../../assets/cost_model.json");

impl CostModel {
    pub fn shipped() -> CostModel {
        serde_json::from_str(COST_MODEL_JSON).expect("assets/cost_model.json is a cost model")
    }

    /// Predicted milliseconds of `m` for an image of `pixels` pixels: the constant term
    /// scaled by `pixels / (width * height)` of the fit (see [`MethodCost`]).
    pub fn predict_ms(
        &self,
        m: &MethodCost,
        triangles: f64,
        covered_pixels: f64,
        pixels: f64,
    ) -> f64 {
        let fit_pixels = self.width as f64 * self.height as f64;
        let scale = if fit_pixels > 0.0 {
            pixels / fit_pixels
        } else {
            1.0
        };
        m.a * scale + m.b * triangles + m.c * covered_pixels
    }
}

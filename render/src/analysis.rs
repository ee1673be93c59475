//! Scene analysis (issue 8): what a scene and view need, measured in one pass over the
//! triangles, and the stage plan derived from it.
//!
//! [`SceneAnalysis::of`] costs O(n log n) for n triangles (a sort of the edges and one of
//! the vertex positions, for the topology; a sort of the projected sizes, for the
//! percentiles) plus the work of a coarse coverage grid (at most 128 x 128 cells, see
//! [`COVERAGE_GRID`]): each triangle tests the cell centres inside its screen bounding
//! box. [`StagePlan::from`] turns the analysis into per-stage decisions, each with its
//! reason. The renderers do not read the plan yet; it is reported.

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

/// Below this many triangles no acceleration structure is suggested: testing every
/// triangle per ray is then cheap (the 32-triangle Cornell box is the case in point).
pub const STRUCTURE_THRESHOLD: usize = 64;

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
    /// closed && consistent_winding && signed_volume > 0.
    pub outward: bool,
    /// Per plane of [`PLANES`]: triangles with vertices on both sides of it (in clip
    /// space of `camera.view_proj()`), not counting triangles wholly outside some plane
    /// (those are rejected before any clipping).
    pub planes_crossed: [usize; 6],
    /// Triangles wholly outside at least one frustum plane.
    pub outside: usize,
    /// Triangles inside every plane (no clipping, no rejection needed).
    pub inside: usize,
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
        let outward = closed && consistent && topo.volume > 0.0;

        let vp = camera.view_proj();
        let (w, h) = (camera.width, camera.height);
        let (gw, gh) = grid_dims(w, h);
        let mut cell_count = vec![0u32; (gw * gh) as usize];
        let mut planes_crossed = [0usize; 6];
        let (mut outside, mut inside) = (0usize, 0usize);
        let mut sizes: Vec<f64> = Vec::with_capacity(scene.indices.len());
        let mut larger_than_bin = 0usize;
        for f in &scene.indices {
            let p = f.map(|i| Vec3::from_array(scene.positions[i as usize]));
            let clip = p.map(|v| vp * v.extend(1.0));
            let d = clip.map(plane_distances);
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
            "{} {}x{}: {} tris, {}{}{}, crosses {} ({} outside, {} inside), bbox px min/med/p90/max {:.1}/{:.1}/{:.1}/{:.0}, {} > {}px bin, coverage {:.1}%, depth complexity {:.2}",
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
        let p = f.map(|i| DVec3::from_array(scene.positions[i as usize].map(|x| x as f64)) - c);
        volume += p[0].dot(p[1].cross(p[2])) / 6.0;
    }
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

/// Which stages a renderer needs for one scene and view. Renderers do not read it yet
/// (a later change wires it in); it is reported.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StagePlan {
    /// False only when no triangle crosses any frustum plane.
    pub clip_needed: Choice<bool>,
    /// True only for closed, consistently wound, outward meshes.
    pub cull_allowed: Choice<bool>,
    /// False below [`STRUCTURE_THRESHOLD`] triangles.
    pub structure_needed: Choice<bool>,
    /// Suggested bin side (pixels) for the tiled rasterizer; 0 means one bin holds the
    /// whole image, so bin queues can be left out.
    pub bin_size: Choice<u32>,
    /// Suggested fine-raster tile side in pixels.
    pub tile_size: Choice<u32>,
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
        } else {
            choice(
                false,
                format!(
                    "no triangle crosses a frustum plane ({} inside, {} wholly outside and rejected)",
                    a.inside, a.outside
                ),
            )
        };
        let cull_allowed = if a.outward {
            choice(
                true,
                "closed, consistently wound, outward mesh: back faces are hidden",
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
            cull_allowed,
            structure_needed,
            bin_size,
            tile_size,
        }
    }
}

impl StagePlan {
    /// Several lines: each decision and its reason.
    pub fn explain(&self) -> String {
        let yn = |b: bool| if b { "yes" } else { "no" };
        format!(
            "clip: {} ({})\ncull: {} ({})\nstructure: {} ({})\nbin size: {} ({})\ntile size: {} ({})",
            yn(self.clip_needed.value),
            self.clip_needed.reason,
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

//! The rules of the stage plan: how a [`SceneAnalysis`] becomes per-stage decisions,
//! each with its reason ([`StagePlan`]). What the renderers do with the plan is
//! [`crate::plan`].

use super::measures::{SceneAnalysis, BIN_SIZE};
use super::topology::MeshTopology;
use crate::camera::Camera;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};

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

    /// The plan of `scene` seen by `camera` (one analysis pass, the topology included).
    pub fn of(scene: &Scene, camera: &Camera) -> StagePlan {
        StagePlan::from(&SceneAnalysis::of(scene, camera))
    }

    /// The plan of `scene` seen by `camera`, with the scene's topology computed once
    /// for every view ([`MeshTopology::of`]).
    pub fn of_view(scene: &Scene, topo: &MeshTopology, camera: &Camera) -> StagePlan {
        StagePlan::from(&SceneAnalysis::of_view(scene, topo, camera))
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

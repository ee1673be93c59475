//! How the stage plan reaches the renderers, and what each one leaves out with it. The
//! plan's rules are [`crate::analysis::plan_rules`]; the wrappers that apply its
//! scene-level decision are [`crate::registry::planned`].
//!
//! **Flow.** The plan is per scene *and* view: the caller computes it once with
//! [`crate::analysis::StagePlan::of`] (`SceneAnalysis::of` + `StagePlan::from`, O(n log
//! n), never inside a timed loop; `StagePlan::of_view` with the scene's
//! `MeshTopology` computed once where there are several views) and hands it over in two
//! steps, both outside timing:
//!
//! - [`Method::prepare_with`](crate::method::Method::prepare_with)`(scene, Some(&plan))`
//!   applies the decisions that belong to the scene (whether to build an acceleration
//!   structure) and then calls
//! - [`Renderer::set_plan`](crate::renderer::Renderer::set_plan)`(Some(&plan))`, which
//!   applies the per-view ones (clipping, the frustum test, culling, bin and tile sizes).
//!   It may build pipelines (cached per variant) or, going back to plan off, a structure
//!   it had left out. Call it again whenever the view changes; `set_plan(None)` is *plan
//!   off*.
//!
//! **Plan off** ([`Method::prepare`](crate::method::Method::prepare), `prepare_with(scene,
//! None)`, `set_plan(None)`) runs every stage that is safe without analysis: every
//! triangle is tested against the frustum and clipped where it crosses a plane, nothing
//! is culled (the scene's
//! `two_sided` flag is not read by the methods), the structure is built, the tiled
//! rasterizer uses its default 128 px bins and 8 px tiles. The CLI's `--plan on|off`
//! (and the report's `--plan on|off|both`) select it.
//!
//! **What is left out, per renderer.**
//!
//! | renderer | with the plan |
//! |---|---|
//! | `cpu-raster`, `gpu-raster-triangle`, `gpu-raster-tiled` | no clipper where no triangle crosses or nearly touches a plane ([`FrustumTest::RejectOnly`]), no frustum test at all where every triangle is inside ([`FrustumTest::None`]; on the GPU both are compiled out through the `FRUSTUM` constant of raster_setup.wgsl), back-face culling where allowed; the tiled rasterizer takes its bin and tile sizes from the plan |
//! | `hw-raster` | nothing: clipping is the hardware's own, and culling, even where the plan allows it, would not keep the bits (the hardware's snapped silhouettes and interpolated depth can let a back face win a pixel: 1 pixel of sphere:2000 zoom50 at 160x120 on lavapipe), so culling stays off |
//! | `cpu-cast:<s>`, `gpu-cast:<s>` | no structure below [`crate::analysis::STRUCTURE_THRESHOLD`] triangles: brute force instead ([`crate::registry::PlannedCast`]) |
//! | `auto` | passes the plan of the view it analysed on to its pick |
//! | `embree`, `cpu-cast:brute-f64`, `*:brute` | nothing (references; brute force builds nothing) |
//!
//! No renderer interpolates an attribute the HitBuffer does not hold: the rasterizers
//! carry only `1/w` and the triangle id through the depth test and get `t`, `u`, `v`
//! from the pixel's ray afterwards, so there are no shading attributes to leave out
//! (the barycentrics that WGSL's `sample_tri` computes are read by no raster kernel:
//! dead code for the shader compiler).
//!
//! **Why the result stays the same bits.** Clipping a triangle that crosses no plane
//! returns the triangle itself, and rejection of one wholly outside a plane is kept
//! unless every triangle is inside; the analysis decides both with a rounding margin
//! ([`crate::analysis::CLIP_MARGIN`]), so a GPU that rounds the transform another way
//! agrees. With culling, the nearest surface along a pixel's ray from an eye outside a
//! closed, consistently outward-wound mesh is a front face, so removing back faces
//! removes only fragments that lose the depth test; the plan allows it only when the
//! whole scene lies beyond the near plane (no front face clipped open, the eye not
//! inside). It assumes no self-intersection that makes a region of negative winding, and
//! in f32 a back face could still beat a front face within rounding at a sample a hair
//! from a silhouette edge (the software rasterizers' exact edge functions make that a
//! matter of ~1e-7 relative depth; `hw-raster`'s snapping made it real, so it does not
//! cull): the tests (`tests/tests/plan.rs`) compare every renderer's bits with the plan
//! on and off on every built-in scene and view and on the stress cases, and the report
//! does on every row it runs. Brute force returns the same
//! bits as every structure by construction (the same ray/triangle test and hit order;
//! on NVIDIA, FMA contraction can differ between the GPU kernels, see the README).
//! Bin and tile sizes never change the tiled rasterizer's result.

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

pub use crate::raster::setup::{FrustumTest, RasterStages};

/// Whether the renderers read the stage plan (`--plan on|off`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PlanMode {
    On,
    Off,
}

impl PlanMode {
    pub fn parse(s: &str) -> Result<PlanMode> {
        match s {
            "on" => Ok(PlanMode::On),
            "off" => Ok(PlanMode::Off),
            _ => bail!("--plan '{s}': expected on or off"),
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            PlanMode::On => "on",
            PlanMode::Off => "off",
        }
    }
}

pub use crate::renderer::PlanUse;

//! How the stage plan reaches the renderers, and what each one leaves
//! out with it.
//!
//! **Flow.** The plan is per scene *and* view: the caller computes it once with
//! [`StagePlan::of`] (`SceneAnalysis::of` + `StagePlan::from`, O(n log n), never inside a
//! timed loop) and hands it over in two steps, both outside timing:
//!
//! - [`Method::prepare_with`]`(scene, Some(&plan))` applies the decisions that belong to
//!   the scene (whether to build an acceleration structure) and then calls
//! - [`Renderer::set_plan`]`(Some(&plan))`, which applies the per-view ones (clipping,
//!   the frustum test, culling, bin and tile sizes). It may build pipelines (cached per
//!   variant) or, going back to plan off, a structure it had left out. Call it again
//!   whenever the view changes; `set_plan(None)` is *plan off*.
//!
//! **Plan off** ([`Method::prepare`], `prepare_with(scene, None)`, `set_plan(None)`)
//! runs every stage that is safe without analysis: every triangle is tested against the
//! frustum and clipped where it crosses a plane, nothing is culled (the scene's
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
//! | `cpu-cast:<s>`, `gpu-cast:<s>` | no structure below [`crate::analysis::STRUCTURE_THRESHOLD`] triangles: brute force instead ([`PlannedCast`]) |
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

use crate::analysis::StagePlan;
use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::method::Method;
use crate::renderer::{BuildInfo, Renderer, Timings};
use crate::scene::Scene;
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

/// The brute-force method of the same family and variant as the ray caster `m` over a
/// structure, by name (`cpu-cast:kdtree` -> `cpu-cast:brute`, `gpu-cast:bvh+x` ->
/// `gpu-cast:brute+x` where that method exists); `None` for every other method.
pub fn brute_fallback(m: Method) -> Option<Method> {
    if m.is_reference() {
        return None;
    }
    let name = m.name();
    let (family, rest) = name.split_once(':')?;
    if family != "cpu-cast" && family != "gpu-cast" {
        return None;
    }
    let (structure, variant) = rest.split_at(rest.find('+').unwrap_or(rest.len()));
    if structure == "brute" || structure == "brute-f64" {
        return None;
    }
    Method::parse(&format!("{family}:brute{variant}")).ok()
}

/// The structure name of a ray caster's method name (`cpu-cast:kdtree+x` -> `kdtree`).
fn structure_name(m: Method) -> String {
    let name = m.name();
    let rest = name.split_once(':').map_or(name.as_str(), |p| p.1);
    rest.split('+').next().unwrap_or(rest).to_string()
}

/// A ray caster (`cpu-cast:<s>` or `gpu-cast:<s>`) that follows the plan's structure
/// decision: it delegates to the method itself, or, where the plan says no structure is
/// needed, to the brute-force method of the same family ([`brute_fallback`], the same
/// ray/triangle test and hit order, so the same bits). Either delegate is prepared when
/// first needed, in `prepare_with` or `set_plan`, never while rendering.
pub struct PlannedCast {
    scene: Scene,
    method: Method,
    fallback: Method,
    structure: String,
    full: Option<Box<dyn Renderer>>,
    brute: Option<Box<dyn Renderer>>,
    /// The plan's reason when the structure is left out.
    skip: Option<String>,
    plan_on: bool,
}

impl PlannedCast {
    /// `method` is a ray caster over a structure and `fallback` its brute-force method
    /// ([`brute_fallback`]).
    pub fn new(
        scene: &Scene,
        method: Method,
        fallback: Method,
        plan: Option<&StagePlan>,
    ) -> Result<PlannedCast> {
        let mut r = PlannedCast {
            scene: scene.clone(),
            method,
            fallback,
            structure: structure_name(method),
            full: None,
            brute: None,
            skip: None,
            plan_on: false,
        };
        r.set_plan(plan)?;
        Ok(r)
    }

    fn active(&mut self) -> &mut Box<dyn Renderer> {
        let slot = if self.skip.is_some() {
            &mut self.brute
        } else {
            &mut self.full
        };
        slot.as_mut()
            .expect("set_plan prepares the active delegate")
    }

    fn active_ref(&self) -> &dyn Renderer {
        let slot = if self.skip.is_some() {
            &self.brute
        } else {
            &self.full
        };
        slot.as_deref()
            .expect("set_plan prepares the active delegate")
    }
}

impl Renderer for PlannedCast {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        self.active().render(cam)
    }
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        self.active().time(cam, warmup, reps)
    }
    fn trace(
        &mut self,
        rays: &crate::rays::RayBuffer,
        query: accel::intersect::Query,
    ) -> Result<crate::rays::Traced> {
        self.active().trace(rays, query)
    }
    fn time_trace(
        &mut self,
        rays: &crate::rays::RayBuffer,
        query: accel::intersect::Query,
        warmup: usize,
        reps: usize,
    ) -> Result<Timings> {
        self.active().time_trace(rays, query, warmup, reps)
    }
    fn set_plan(&mut self, plan: Option<&StagePlan>) -> Result<()> {
        self.plan_on = plan.is_some();
        self.skip = plan
            .filter(|p| !p.structure_needed.value)
            .map(|p| p.structure_needed.reason.clone());
        if self.skip.is_some() {
            if self.brute.is_none() {
                // The fallback is Brute, which `prepare` returns as itself (no recursion).
                self.brute = Some(self.fallback.prepare(&self.scene)?);
            }
        } else if self.full.is_none() {
            self.full = Some(self.method.prepare(&self.scene)?);
        }
        Ok(())
    }
    fn plan_use(&self) -> PlanUse {
        PlanUse {
            plan_on: self.plan_on,
            applies: true,
            note: "a ray caster clips and culls nothing".into(),
            skipped: self
                .skip
                .iter()
                .map(|r| {
                    format!(
                        "the {} build ({r}): {} instead, the same bits",
                        self.structure,
                        self.fallback.name()
                    )
                })
                .collect(),
            culling: false,
            back_faces_culled: None,
            triangles_clipped: None,
            settings: Vec::new(),
        }
    }
    fn build_info(&self) -> BuildInfo {
        let mut info = self.active_ref().build_info();
        info.notes = format!("{}; {}", self.plan_use().summary(), info.notes);
        info
    }
}

/// A renderer with no stage a plan can leave out (the references, brute force), wrapped
/// by [`Method::prepare_with`] so that it says so with the plan on.
pub struct NoPlan {
    inner: Box<dyn Renderer>,
    note: &'static str,
    plan_on: bool,
}

impl NoPlan {
    pub fn new(inner: Box<dyn Renderer>, note: &'static str) -> NoPlan {
        NoPlan {
            inner,
            note,
            plan_on: false,
        }
    }
}

impl Renderer for NoPlan {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        self.inner.render(cam)
    }
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        self.inner.time(cam, warmup, reps)
    }
    fn trace(
        &mut self,
        rays: &crate::rays::RayBuffer,
        query: accel::intersect::Query,
    ) -> Result<crate::rays::Traced> {
        self.inner.trace(rays, query)
    }
    fn time_trace(
        &mut self,
        rays: &crate::rays::RayBuffer,
        query: accel::intersect::Query,
        warmup: usize,
        reps: usize,
    ) -> Result<Timings> {
        self.inner.time_trace(rays, query, warmup, reps)
    }
    fn set_plan(&mut self, plan: Option<&StagePlan>) -> Result<()> {
        self.plan_on = plan.is_some();
        Ok(())
    }
    fn plan_use(&self) -> PlanUse {
        PlanUse::not_applicable(self.plan_on, self.note)
    }
    fn build_info(&self) -> BuildInfo {
        self.inner.build_info()
    }
}

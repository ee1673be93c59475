//! The wrappers [`Method::prepare_with`] puts around a method for the stage plan:
//! [`PlannedCast`] (a ray caster over a structure that casts brute force where the plan
//! says no structure is needed) and [`NoPlan`] (a renderer with no stage to leave out).

use crate::analysis::StagePlan;
use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::method::Method;
use crate::renderer::{BuildInfo, PlanUse, Renderer, Timings};
use crate::scene::Scene;
use anyhow::Result;

/// A ray caster (`cpu-cast:<s>` or `gpu-cast:<s>`) that follows the plan's structure
/// decision: it delegates to the method itself, or, where the plan says no structure is
/// needed, to the brute-force method of the same family ([`Method::brute_fallback`], the same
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
    /// ([`Method::brute_fallback`]).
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
            structure: method
                .structure()
                .map_or_else(|| method.name(), |k| k.name().to_string()),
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

//! The renderer contract: the `Renderer` trait every method implements, what it reports
//! (`BuildInfo`, `Timings`, `Clock`) and what it did with the stage plan (`PlanUse`).
//! It imports only the camera, the HitBuffer, the ray buffer and the plan type, so the
//! renderers and the registry (`registry/`) both import it and not each other.

use crate::camera::Camera;
use crate::hitbuffer::HitBuffer;
use crate::rays::{RayBuffer, Traced};
use accel::intersect::Query;
use accel::BuildStats;
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// How the render time was taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Clock {
    /// `std::time::Instant` around the whole render on the CPU.
    Wall,
    /// GPU timestamp queries around the dispatch/draw (wall times are kept too).
    GpuTimestamp,
    /// Wall clock around submit and wait (the adapter has no timestamp queries).
    WallSubmitWait,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Timings {
    pub clock: Clock,
    /// Per timed run, milliseconds of the render alone (GPU time where `clock` says so).
    pub render_ms: Vec<f64>,
    /// Per timed run, wall milliseconds (submit to completion for GPU methods).
    pub wall_ms: Vec<f64>,
    /// GPU methods: the median SM clock (MHz) over the kept samples, where NVML reads
    /// it (`gpu::clock`); `None` elsewhere.
    pub gpu_clock_mhz: Option<f64>,
    /// Samples discarded because the SM clock was low, and taken again.
    pub discarded_samples: usize,
    /// How the GPU clock was checked: "nvml", "calibrated (...)", "clock not read (...)";
    /// "cpu" for CPU methods.
    pub clock_check: String,
}

impl Timings {
    /// Wall-clock timings of a CPU method.
    pub fn cpu_wall(ms: Vec<f64>) -> Timings {
        Timings {
            clock: Clock::Wall,
            render_ms: ms.clone(),
            wall_ms: ms,
            gpu_clock_mhz: None,
            discarded_samples: 0,
            clock_check: "cpu".into(),
        }
    }
}

/// Build (structure, upload) information of a prepared method.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct BuildInfo {
    /// Structure build time (0 where there is none).
    pub build_ms: f64,
    /// Upload to the GPU (0 for CPU methods).
    pub upload_ms: f64,
    /// Bytes of the structure (nodes and references; triangles excluded).
    pub structure_bytes: usize,
    pub stats: Option<BuildStatsJson>,
    /// Free text: what was built with which parameters.
    pub notes: String,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct BuildStatsJson {
    pub nodes: usize,
    pub leaves: usize,
    pub max_leaf_depth: u32,
    pub mean_leaf_depth: f64,
    pub mean_prims_per_leaf: f64,
    pub references: usize,
    pub bytes: usize,
    pub sah_cost: f64,
}

impl From<&BuildStats> for BuildStatsJson {
    fn from(s: &BuildStats) -> Self {
        BuildStatsJson {
            nodes: s.nodes,
            leaves: s.leaves,
            max_leaf_depth: s.max_leaf_depth,
            mean_leaf_depth: s.mean_leaf_depth,
            mean_prims_per_leaf: s.mean_prims_per_leaf,
            references: s.references,
            bytes: s.bytes,
            sah_cost: s.sah_cost,
        }
    }
}

/// A method prepared for one scene.
pub trait Renderer {
    /// Renders one frame and returns its HitBuffer.
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer>;
    /// Times `reps` renders after `warmup` untimed ones. GPU methods override this to
    /// time without reading the HitBuffer back.
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        for _ in 0..warmup {
            self.render(cam)?;
        }
        let mut ms = Vec::with_capacity(reps);
        for _ in 0..reps {
            let t0 = Instant::now();
            std::hint::black_box(self.render(cam)?);
            ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        Ok(Timings::cpu_wall(ms))
    }
    /// Traces a ray buffer: closest hit (a HitBuffer of `rays x 1`) or any hit (a bit
    /// per ray). Rays that are not [`valid`](crate::rays::RayEntry::is_valid) are misses.
    /// Ray casters and Embree implement it; the default is the error of a method that
    /// serves primary rays only ([`Method::serves_primary_only`]).
    fn trace(&mut self, rays: &RayBuffer, query: Query) -> Result<Traced> {
        let _ = (rays, query);
        anyhow::bail!(
            "this method serves primary rays only (it rasterizes the camera's view); trace ray buffers with a ray caster or embree"
        )
    }
    /// Times `reps` traces of `rays` after `warmup` untimed ones, with the contract of
    /// [`Renderer::time`] (GPU methods: timestamps, no read-back).
    fn time_trace(
        &mut self,
        rays: &RayBuffer,
        query: Query,
        warmup: usize,
        reps: usize,
    ) -> Result<Timings> {
        for _ in 0..warmup {
            self.trace(rays, query)?;
        }
        let mut ms = Vec::with_capacity(reps);
        for _ in 0..reps {
            let t0 = Instant::now();
            std::hint::black_box(self.trace(rays, query)?);
            ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        Ok(Timings::cpu_wall(ms))
    }
    fn build_info(&self) -> BuildInfo;
    /// Takes the stage plan for the frames that follow (`None`: plan off, every stage).
    /// Called outside timing, once per view; it may build pipelines or a structure. The
    /// default ignores the plan: the renderer has no stage a plan can leave out.
    fn set_plan(&mut self, plan: Option<&crate::analysis::StagePlan>) -> Result<()> {
        let _ = plan;
        Ok(())
    }
    /// What the plan changed in the last frame (see [`PlanUse`]).
    fn plan_use(&self) -> PlanUse {
        PlanUse::not_applicable(false, "this renderer runs every stage")
    }
}

/// What a renderer did with the plan in its last frame, from its own state and
/// counters (not from the plan's values).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct PlanUse {
    /// A plan was given (plan on).
    pub plan_on: bool,
    /// The renderer has stages a plan can leave out or settings it can take.
    pub applies: bool,
    /// Stages left out, each `stage (the plan's reason)`.
    pub skipped: Vec<String>,
    /// Settings taken from the plan, each `setting (reason)`.
    pub settings: Vec<String>,
    /// The last frame ran with back-face culling on (the flag or pipeline state the
    /// renderer actually used).
    pub culling: bool,
    /// Back faces the renderer counted as culled in its last frame; `None` where it
    /// cannot count them (`hw-raster`: fixed-function culling) or never culls.
    pub back_faces_culled: Option<u64>,
    /// Triangles the renderer clipped (needed clipping and kept a piece) in its last
    /// frame; `None` where not counted.
    pub triangles_clipped: Option<u64>,
    /// Anything else worth saying (why nothing applies).
    pub note: String,
}

impl PlanUse {
    /// A renderer with nothing a plan could change.
    pub fn not_applicable(plan_on: bool, note: &str) -> PlanUse {
        PlanUse {
            plan_on,
            applies: false,
            note: note.into(),
            ..Default::default()
        }
    }

    /// One line for notes and the report.
    pub fn summary(&self) -> String {
        let mut s = if !self.plan_on {
            "plan off: every stage".to_string()
        } else if !self.applies {
            format!("plan on: nothing to leave out ({})", self.note)
        } else if self.skipped.is_empty() {
            "plan on: nothing left out".to_string()
        } else {
            format!("plan on: left out {}", self.skipped.join("; "))
        };
        if !self.settings.is_empty() {
            s.push_str(&format!("; from the plan: {}", self.settings.join("; ")));
        }
        if let Some(n) = self.back_faces_culled {
            s.push_str(&format!("; {n} back faces culled"));
        }
        if let Some(n) = self.triangles_clipped {
            s.push_str(&format!("; {n} triangles clipped"));
        }
        s
    }
}

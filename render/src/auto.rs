//! The `auto` method: analyses the scene for the camera, predicts each
//! candidate method's render time with the shipped cost model
//! (`assets/cost_model.json`, see [`crate::analysis::CostModel`]) and delegates to the
//! one predicted fastest.
//!
//! Candidates: the GPU methods of the model when the GPU adapter is a real one (not
//! CPU-emulated like lavapipe), else its CPU methods. The reference oracles (`embree`,
//! `cpu-cast:brute-f64`) are never candidates. The model was fitted on one machine's
//! rows (the build info names it), so on other machines the pick is a guess with that
//! machine's ratios.
//!
//! `prepare` picks for the base view at 1920x1080 (so `build_info` is meaningful before
//! any render); `render` and `time` analyse the camera they are given (once per
//! distinct camera) and, when that changes the pick, prepare the new delegate then and
//! keep it cached by method.
//!
//! With the plan on (`prepare_with(.., Some(plan))` or `set_plan(Some(..))`) the delegate
//! gets the stage plan of the analysis `auto` made for the camera
//! ([`crate::plan`]); plan off, it runs every stage.

use crate::analysis::{CostModel, SceneAnalysis, StagePlan};
use crate::camera::{Camera, View};
use crate::hitbuffer::HitBuffer;
use crate::method::Method;
use crate::renderer::{BuildInfo, Renderer, Timings};
use crate::scene::Scene;
use anyhow::{anyhow, Result};
use std::collections::HashMap;

/// The size `prepare` picks for before a camera is known (the report's default).
pub const DEFAULT_SIZE: (u32, u32) = (1920, 1080);

/// Whether `auto` picks among GPU methods: there is a GPU adapter and it is not
/// CPU-emulated. Opens the shared GPU context on first call.
pub fn uses_gpu() -> bool {
    crate::gpu::context::real_gpu_available()
}

/// Methods `auto` may pick from, with their model entries.
fn candidates(model: &CostModel, gpu: bool) -> Vec<(Method, &crate::analysis::MethodCost)> {
    model
        .methods
        .iter()
        .filter(|m| m.gpu == gpu)
        .filter_map(|m| Method::parse(&m.method).ok().map(|k| (k, m)))
        .filter(|(k, _)| !k.is_reference() && *k != Method::Auto && k.is_gpu() == gpu)
        .collect()
}

/// Predicted milliseconds per candidate for the analysed view, fastest first.
pub fn predictions(model: &CostModel, a: &SceneAnalysis, gpu: bool) -> Vec<(Method, f64)> {
    let pixels = a.width as f64 * a.height as f64;
    predictions_for(model, a.triangles as f64, a.covered_pixels, pixels, gpu)
}

/// Predicted milliseconds per candidate for a triangle count, covered pixel count and
/// image pixel count, fastest first.
pub fn predictions_for(
    model: &CostModel,
    triangles: f64,
    covered_pixels: f64,
    pixels: f64,
    gpu: bool,
) -> Vec<(Method, f64)> {
    let mut v: Vec<(Method, f64)> = candidates(model, gpu)
        .into_iter()
        .map(|(k, m)| (k, model.predict_ms(m, triangles, covered_pixels, pixels)))
        .collect();
    v.sort_by(|x, y| x.1.total_cmp(&y.1));
    v
}

type CamKey = [u32; 18];

fn cam_key(c: &Camera) -> CamKey {
    let mut k = [0u32; 18];
    let f = [
        c.eye.x,
        c.eye.y,
        c.eye.z,
        c.forward.x,
        c.forward.y,
        c.forward.z,
        c.right.x,
        c.right.y,
        c.right.z,
        c.up.x,
        c.up.y,
        c.up.z,
        c.fov_y,
        c.near,
        c.far,
    ];
    for (i, v) in f.iter().enumerate() {
        k[i] = v.to_bits();
    }
    k[15] = c.width;
    k[16] = c.height;
    k
}

pub struct AutoRenderer {
    scene: Scene,
    model: CostModel,
    gpu: bool,
    delegates: HashMap<Method, Box<dyn Renderer>>,
    current: Method,
    current_key: CamKey,
    notes: String,
    /// Whether delegates get the plan of the camera's analysis.
    plan_on: bool,
}

impl AutoRenderer {
    pub fn new(scene: &Scene) -> Result<AutoRenderer> {
        let model = CostModel::shipped();
        let gpu = uses_gpu();
        let (w, h) = DEFAULT_SIZE;
        let cam = crate::camera_for(scene, View::Base, w, h);
        let mut r = AutoRenderer {
            scene: scene.clone(),
            model,
            gpu,
            delegates: HashMap::new(),
            current: Method::Embree,
            current_key: [u32::MAX; 18],
            notes: String::new(),
            plan_on: false,
        };
        r.select(&cam)?;
        Ok(r)
    }

    /// The method picked for the last camera.
    pub fn pick(&self) -> Method {
        self.current
    }

    fn select(&mut self, cam: &Camera) -> Result<()> {
        let key = cam_key(cam);
        if key == self.current_key {
            return Ok(());
        }
        let a = SceneAnalysis::of(&self.scene, cam);
        let pred = predictions(&self.model, &a, self.gpu);
        let &(pick, _) = pred.first().ok_or_else(|| {
            anyhow!(
                "auto: the cost model has no {} candidate methods",
                if self.gpu { "GPU" } else { "CPU" }
            )
        })?;
        let plan = self.plan_on.then(|| StagePlan::from(&a));
        if !self.delegates.contains_key(&pick) {
            let r = pick.prepare_with(&self.scene, plan.as_ref())?;
            self.delegates.insert(pick, r);
        } else {
            self.delegates
                .get_mut(&pick)
                .expect("checked")
                .set_plan(plan.as_ref())?;
        }
        self.current = pick;
        self.current_key = key;
        let listed: Vec<String> = pred
            .iter()
            .map(|(m, ms)| format!("{} {:.3}", m.name(), ms))
            .collect();
        self.notes = format!(
            "auto picked {} for {}x{} ({} candidates; predicted ms: {}; triangles {}, covered px {:.0} estimated; cost model fitted on {} rows of {}, machine {} / {})",
            pick.name(),
            cam.width,
            cam.height,
            if self.gpu { "GPU" } else { "CPU" },
            listed.join(", "),
            a.triangles,
            a.covered_pixels,
            self.model.methods.iter().map(|m| m.rows).sum::<usize>(),
            self.model.source,
            self.model.gpu_adapter,
            self.model.cpu,
        );
        Ok(())
    }

    fn delegate(&mut self) -> &mut Box<dyn Renderer> {
        self.delegates
            .get_mut(&self.current)
            .expect("the current pick is always prepared")
    }
}

impl Renderer for AutoRenderer {
    fn render(&mut self, cam: &Camera) -> Result<HitBuffer> {
        self.select(cam)?;
        self.delegate().render(cam)
    }
    fn time(&mut self, cam: &Camera, warmup: usize, reps: usize) -> Result<Timings> {
        self.select(cam)?;
        self.delegate().time(cam, warmup, reps)
    }
    /// Plan on or off for the delegates; the plan itself comes from `auto`'s own
    /// analysis of each camera (the same analysis, so the same plan, as the caller's).
    fn set_plan(&mut self, plan: Option<&StagePlan>) -> Result<()> {
        self.plan_on = plan.is_some();
        let d = self
            .delegates
            .get_mut(&self.current)
            .expect("the current pick is always prepared");
        d.set_plan(plan)
    }
    fn plan_use(&self) -> crate::plan::PlanUse {
        let mut u = self.delegates[&self.current].plan_use();
        u.note = format!("via auto's pick {}; {}", self.current.name(), u.note);
        u
    }
    fn build_info(&self) -> BuildInfo {
        let mut info = self.delegates[&self.current].build_info();
        info.notes = format!("{}; delegate: {}", self.notes, info.notes);
        info
    }
}

//! One result row per scene x view x method, and the files they are written to.

use super::row_status::RowStatus;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Row {
    pub scene: String,
    /// What the scene stands for in the report (a built-in stand-in says so).
    pub scene_label: String,
    pub triangles: usize,
    pub view: String,
    pub width: u32,
    pub height: u32,
    pub method: String,
    /// "reference", "ray caster" or "rasterizer".
    pub family: String,
    pub gpu: bool,
    /// "ok", or why the row has no figures ("skipped: ...", "not run: ..." where a GPU
    /// kernel stopped early, "failed: ...").
    pub status: RowStatus,
    /// How `render_*` was timed: wall, gpu-timestamp, wall-submit-wait.
    pub clock: String,
    pub reps: usize,
    pub render_median_ms: f64,
    pub render_min_ms: f64,
    pub render_max_ms: f64,
    /// Interquartile range of the render time, in ms.
    pub render_iqr_ms: f64,
    pub wall_median_ms: f64,
    pub fps: f64,
    /// Primary rays (pixels) per second over the render median, in millions.
    pub mrays_per_s: f64,
    /// Triangles per second over the render median, in millions.
    pub mtris_per_s: f64,
    pub build_ms: f64,
    pub upload_ms: f64,
    pub structure_bytes: usize,
    pub nodes: usize,
    pub max_leaf_depth: u32,
    pub sah_cost: f64,
    pub coverage: f64,
    pub errors: usize,
    pub errors_hit_vs_miss: usize,
    pub errors_at_edges: usize,
    pub depth_ties: usize,
    pub edge_ties: usize,
    pub max_rel_t_err: f64,
    pub rms_rel_t_err: f64,
    pub non_finite: usize,
    pub notes: String,
    /// How the row's main figures ran: "on" (the renderer read the stage plan of the
    /// scene and view) or "off" (every stage); empty in results from before the plan.
    #[serde(default)]
    pub plan: String,
    /// What the renderer left out in the main run, from its own counters and state.
    #[serde(default)]
    pub plan_use: Option<render::plan::PlanUse>,
    /// The same renderer and view run again with the plan off (`--plan both`).
    #[serde(default)]
    pub plan_off: Option<PlanOffRun>,
    /// Per timing round, the median of the row's timed frames in that round (ms); the
    /// row's `render_median_ms` is the median of these (`report::rounds`).
    #[serde(default)]
    pub round_medians_ms: Vec<f64>,
    /// Largest over smallest round median (REPORT.md flags rows over 1.10).
    #[serde(default)]
    pub round_spread: f64,
    /// GPU rows: the median SM clock (MHz) during the kept samples, where NVML reads it.
    #[serde(default)]
    pub gpu_clock_mhz: Option<f64>,
    /// GPU rows: samples discarded for a low SM clock and taken again.
    #[serde(default)]
    pub discarded_samples: usize,
    /// How the GPU clock was checked ("nvml ...", "calibrated: ...", "clock not read (...)"),
    /// "cpu" for CPU rows.
    #[serde(default)]
    pub clock_check: String,
    /// CPU rows: the worker threads the method ran on (rayon's pool); 0 for GPU rows.
    #[serde(default)]
    pub threads: usize,
    /// The row's HitBuffer against the f64 oracle (`report::oracle`); `None` in
    /// results from before the oracle figures.
    #[serde(default)]
    pub oracle: Option<OracleFigures>,
}

/// A row's error figures against the f64 oracle (`render::hitbuffer::compare` with the
/// oracle's HitBuffer as the reference).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct OracleFigures {
    /// The oracle that rendered the reference: `cpu-cast:brute-f64` where triangles x
    /// pixels is within `--max-brute-work`, else `cpu-cast:bvh-f64` (the same bits).
    pub oracle: String,
    pub rays: usize,
    /// A different triangle at a different distance, or a hit against a miss.
    pub errors: usize,
    /// The part of `errors` where the oracle's hit grazes an edge: cracks.
    pub errors_at_edges: usize,
    pub errors_hit_vs_miss: usize,
    pub depth_ties: usize,
    pub edge_ties: usize,
    pub max_rel_t_err: f64,
    pub rms_rel_t_err: f64,
    /// Closed meshes only: rays the method misses where the oracle hits.
    pub leaks: Option<usize>,
}

impl OracleFigures {
    /// Errors per million rays.
    pub fn errors_per_million(&self) -> f64 {
        self.errors as f64 * 1e6 / self.rays.max(1) as f64
    }
}

/// A row's second run, with the plan off: every stage, no culling, structure built,
/// default bin and tile sizes.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PlanOffRun {
    /// "ok", or "not run: ..." / "failed: ...".
    pub status: RowStatus,
    pub clock: String,
    pub render_median_ms: f64,
    pub render_iqr_ms: f64,
    pub wall_median_ms: f64,
    /// Build time with the plan off (a structure the plan left out is built now).
    pub build_ms: f64,
    /// Pixels whose id, t, u or v bits differ from the plan-on HitBuffer (0: the same).
    pub differing_pixels: usize,
    /// Per timing round, the median of the plan-off frames (ms).
    #[serde(default)]
    pub round_medians_ms: Vec<f64>,
    #[serde(default)]
    pub round_spread: f64,
}

impl Row {
    pub fn ok(&self) -> bool {
        self.status.is_ok()
    }

    /// Sets the status from `e`; a "not run" row loses every measured figure.
    pub fn set_failed(&mut self, e: &anyhow::Error) {
        let status = RowStatus::of_error(e);
        if status.is_not_run() {
            let r0 = std::mem::take(self);
            *self = Row {
                scene: r0.scene,
                scene_label: r0.scene_label,
                triangles: r0.triangles,
                view: r0.view,
                width: r0.width,
                height: r0.height,
                method: r0.method,
                family: r0.family,
                gpu: r0.gpu,
                reps: r0.reps,
                plan: r0.plan,
                build_ms: r0.build_ms,
                upload_ms: r0.upload_ms,
                structure_bytes: r0.structure_bytes,
                nodes: r0.nodes,
                max_leaf_depth: r0.max_leaf_depth,
                sah_cost: r0.sah_cost,
                // (no notes: they were taken before the render, with the counts of the run before)
                ..Default::default()
            };
        }
        self.status = status;
    }
}

/// A point of the scaling sweep (time against triangle count).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SweepPoint {
    pub method: String,
    pub scene: String,
    pub triangles: usize,
    pub render_median_ms: f64,
    pub build_ms: f64,
    pub errors: usize,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Machine {
    pub date_utc: String,
    pub cpu: String,
    pub cpu_threads: usize,
    pub os: String,
    pub gpu_adapter: String,
    pub gpu_backend: String,
    pub gpu_driver: String,
    pub gpu_timestamps: bool,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Results {
    pub command: String,
    pub machine: Machine,
    pub width: u32,
    pub height: u32,
    /// Timed frames and warm-up frames per row and round (fewer for long frames,
    /// `report::rounds::frames_per_round`).
    pub reps: usize,
    pub warmup: usize,
    /// Interleaved timing rounds per scene (`report::rounds`).
    #[serde(default)]
    pub rounds: usize,
    /// How the image size and run length were chosen (`report::scale`).
    #[serde(default)]
    pub scale_note: String,
    /// True when the run was stopped (Ctrl-C) before it finished.
    pub interrupted: bool,
    pub rows: Vec<Row>,
    pub sweep: Vec<SweepPoint>,
    /// The stress cases (render::stress), one row per case x method; empty with --no-stress.
    #[serde(default)]
    pub stress: Vec<render::stress::StressRow>,
    #[serde(default)]
    pub stress_size: String,
    /// Per scene and view: the scene analysis, the stage plan the renderers read, and
    /// `auto`'s picks against the fastest measured method.
    #[serde(default)]
    pub plans: Vec<PlanRow>,
    /// The ray workloads: per scene, view, workload and method (`report::workload_rows`).
    #[serde(default)]
    pub workloads: Vec<WorkloadRow>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PlanRow {
    pub scene: String,
    pub view: String,
    /// `SceneAnalysis::summary`.
    pub analysis: String,
    /// `StagePlan::explain`.
    pub plan: String,
    /// The plan itself (what the renderers read).
    #[serde(default)]
    pub stage_plan: Option<render::analysis::StagePlan>,
    /// Milliseconds of the analysis and plan (not part of any render time): the scene's
    /// topology (computed once per scene) plus this view's pass.
    #[serde(default)]
    pub analysis_ms: f64,
    /// `auto`'s pick for this view among the GPU methods and among the CPU methods,
    /// against the fastest measured candidate.
    #[serde(default)]
    pub auto: Vec<AutoPick>,
}

/// What `auto` picks (or would pick) for one scene and view among one pool of
/// candidates, and how far that is from the fastest of them as measured in this run.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct AutoPick {
    /// "gpu" (candidates on a machine with a real GPU) or "cpu" (without one).
    pub pool: String,
    /// `auto` picks from this pool on this machine, so its own row ran this pick.
    pub used_here: bool,
    pub pick: String,
    pub predicted_ms: f64,
    /// Measured milliseconds of the pick: its own row (plan on, like every candidate's),
    /// so the regret is 0 exactly when the pick is the fastest.
    pub pick_ms: Option<f64>,
    /// The `auto` row's own median where `used_here` (auto delegating to the pick: the
    /// same work, timed in another run).
    pub auto_row_ms: Option<f64>,
    /// The fastest measured candidate of the pool and its median.
    pub best: String,
    pub best_ms: Option<f64>,
    /// `(pick_ms - best_ms) / best_ms * 100`.
    pub regret_pct: Option<f64>,
    /// Candidates of the pool, and how many of them have a measured row here.
    pub candidates: usize,
    pub measured: usize,
}

pub const CSV_HEADER: &str = "scene,scene_label,triangles,view,width,height,method,family,gpu,status,clock,reps,render_median_ms,render_min_ms,render_max_ms,render_iqr_ms,wall_median_ms,fps,mrays_per_s,mtris_per_s,build_ms,upload_ms,structure_bytes,nodes,max_leaf_depth,sah_cost,coverage,errors,errors_hit_vs_miss,errors_at_edges,depth_ties,edge_ties,max_rel_t_err,rms_rel_t_err,non_finite,notes,plan,plan_off_median_ms,plan_off_differing_pixels,round_medians_ms,round_spread,gpu_clock_mhz,discarded_samples,threads,oracle,oracle_errors,oracle_errors_at_edges,oracle_depth_ties,oracle_edge_ties,oracle_max_rel_t_err,oracle_rms_rel_t_err,oracle_leaks";

fn q(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

pub fn to_csv(rows: &[Row]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            q(&r.scene), q(&r.scene_label), r.triangles, r.view, r.width, r.height, q(&r.method), q(&r.family), r.gpu, q(&r.status.to_string()), r.clock, r.reps,
            r.render_median_ms, r.render_min_ms, r.render_max_ms, r.render_iqr_ms, r.wall_median_ms, r.fps, r.mrays_per_s, r.mtris_per_s,
            r.build_ms, r.upload_ms, r.structure_bytes, r.nodes, r.max_leaf_depth, r.sah_cost, r.coverage, r.errors, r.errors_hit_vs_miss,
            r.errors_at_edges, r.depth_ties, r.edge_ties, r.max_rel_t_err, r.rms_rel_t_err, r.non_finite, q(&r.notes),
            r.plan,
            r.plan_off.as_ref().filter(|p| p.status.is_ok()).map(|p| p.render_median_ms.to_string()).unwrap_or_default(),
            r.plan_off.as_ref().filter(|p| p.status.is_ok()).map(|p| p.differing_pixels.to_string()).unwrap_or_default(),
            q(&r.round_medians_ms.iter().map(|m| format!("{m}")).collect::<Vec<_>>().join(" ")),
            r.round_spread,
            r.gpu_clock_mhz.map(|m| m.to_string()).unwrap_or_default(),
            r.discarded_samples,
            r.threads,
        ));
        out.pop();
        out.push_str(&oracle_csv(r.oracle.as_ref()));
        out.push('\n');
    }
    out
}

/// The oracle columns of a CSV line (empty fields where the row has none).
fn oracle_csv(o: Option<&OracleFigures>) -> String {
    match o {
        None => ",,,,,,,,".into(),
        Some(o) => format!(
            ",{},{},{},{},{},{},{},{}",
            q(&o.oracle),
            o.errors,
            o.errors_at_edges,
            o.depth_ties,
            o.edge_ties,
            o.max_rel_t_err,
            o.rms_rel_t_err,
            o.leaks.map(|l| l.to_string()).unwrap_or_default()
        ),
    }
}

/// Median, min, max and interquartile range of a sample.
pub fn summary(xs: &[f64]) -> (f64, f64, f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0, 0.0, 0.0);
    }
    let mut v = xs.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let at = |p: f64| {
        let x = p * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x.fract());
        if i + 1 < v.len() {
            v[i] * (1.0 - f) + v[i + 1] * f
        } else {
            v[i]
        }
    };
    (at(0.5), v[0], v[v.len() - 1], at(0.75) - at(0.25))
}

/// One method on one workload of one scene and view (`report::workload_rows`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct WorkloadRow {
    pub scene: String,
    pub view: String,
    pub workload: String,
    /// "closest" or "any".
    pub query: String,
    pub method: String,
    pub gpu: bool,
    /// Rays traced (what Mrays/s counts).
    pub rays: usize,
    /// "ok", or why there is no figure.
    pub status: RowStatus,
    pub median_ms: f64,
    pub mrays_per_s: f64,
    pub round_medians_ms: Vec<f64>,
    pub round_spread: f64,
    pub clock: String,
    pub gpu_clock_mhz: Option<f64>,
    pub discarded_samples: usize,
    pub build_ms: f64,
    /// Against Embree: errors (a different hit/miss, or a different triangle at a
    /// different distance), of which cracks at edges, and ties (counted apart).
    pub errors: usize,
    pub errors_at_edges: usize,
    pub ties: usize,
    /// Rays whose closest hit is their own origin triangle, by the method and by Embree.
    pub self_intersections: usize,
    pub reference_self_intersections: usize,
    /// The same rays against the f64 oracle (`report::workload_rows`); `None` in results
    /// from before these figures, or where the oracle did not run.
    #[serde(default)]
    pub oracle: Option<WorkloadOracle>,
}

impl WorkloadRow {
    pub fn ok(&self) -> bool {
        self.status.is_ok()
    }
}

/// A workload row's errors against the f64 oracle, counted as against Embree (errors,
/// of which cracks at edges, and ties apart; self-intersections left out).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct WorkloadOracle {
    /// `cpu-cast:bvh-f64` for the secondary workloads, the main rows' oracle for primary.
    pub oracle: String,
    pub errors: usize,
    pub errors_at_edges: usize,
    pub ties: usize,
}

//! The report's ray workloads (`render::workload`): per scene and view, the secondary
//! workloads (shadow, ao, diffuse, random) generated once from Embree's primary hits of
//! that view, traced by every ray caster of `--workload-methods`, validated ray by ray
//! against Embree (`render::ray_compare`) and timed in interleaved rounds like the
//! primary rows (`report::rounds`). The `primary` workload is the report's main rows
//! (the same rays, through the camera path): its figures are taken from there.

use super::results::{Row, WorkloadOracle, WorkloadRow};
use super::rounds;
use super::row_status::RowStatus;
use anyhow::Result;
use render::workload::{Workload, WorkloadRays};
use render::{Method, Renderer};

/// The casters traced on every workload when `--workload-methods` is not given: the
/// reference and one row per structure family on each side (brute force is left out:
/// it is all triangle tests whatever the rays).
pub const DEFAULT_METHODS: [&str; 11] = [
    "embree",
    "cpu-cast:bvh",
    "cpu-cast:bvh8",
    "cpu-cast:bvh8-packet",
    "cpu-cast:kdtree",
    "cpu-cast:octree",
    "gpu-cast:bvh",
    "gpu-cast:cwbvh",
    "gpu-cast:kdtree",
    "gpu-cast:octree",
    "gpu-cast:octree-seed",
];

/// Workload rows of `primary` from the main rows of the same scene and view.
pub fn primary_rows(rows: &[Row], methods: &[Method], scene: &str, view: &str) -> Vec<WorkloadRow> {
    methods
        .iter()
        .filter_map(|m| {
            let name = m.name();
            rows.iter()
                .find(|r| r.scene == scene && r.view == view && r.method == name)
                .map(|r| WorkloadRow {
                    scene: scene.into(),
                    view: view.into(),
                    workload: Workload::Primary.name().into(),
                    query: "closest".into(),
                    method: name,
                    gpu: r.gpu,
                    rays: (r.width * r.height) as usize,
                    status: r.status.clone(),
                    median_ms: r.render_median_ms,
                    mrays_per_s: r.mrays_per_s,
                    round_medians_ms: r.round_medians_ms.clone(),
                    round_spread: r.round_spread,
                    clock: r.clock.clone(),
                    gpu_clock_mhz: r.gpu_clock_mhz,
                    discarded_samples: r.discarded_samples,
                    build_ms: r.build_ms,
                    errors: r.errors,
                    errors_at_edges: r.errors_at_edges,
                    ties: r.depth_ties + r.edge_ties,
                    oracle: r.oracle.as_ref().map(|o| WorkloadOracle {
                        oracle: o.oracle.clone(),
                        errors: o.errors,
                        errors_at_edges: o.errors_at_edges,
                        ties: o.depth_ties + o.edge_ties,
                    }),
                    ..Default::default()
                })
        })
        .collect()
}

/// A prepared caster of the scene and what it gets to trace.
pub struct Caster<'a> {
    pub method: Method,
    pub renderer: &'a mut dyn Renderer,
}

/// Errors, cracks and ties of one comparison, counted as the rows count them.
fn counts(c: &render::ray_compare::RayComparison) -> (usize, usize, usize) {
    let mut edges_ties = (0, 0);
    if let Some(cl) = &c.closest {
        edges_ties = (cl.errors_at_edges, cl.ties());
    }
    if let Some(a) = &c.any {
        edges_ties.1 = a.edge_ties + a.range_ties;
    }
    (c.errors(), edges_ties.0, edges_ties.1)
}

/// Validates and times the secondary workloads `ws` (one view's) with every caster, in
/// `n_rounds` interleaved rounds. `reference` is Embree's trace of each workload;
/// `oracle` (the f64 BVH oracle, `cpu-cast:bvh-f64`) traces them too, and every caster's
/// answer (Embree's row included) is also compared with its.
#[allow(clippy::too_many_arguments)]
pub fn run_view(
    scene: &str,
    view: &str,
    ws: &[WorkloadRays],
    casters: &mut [Caster<'_>],
    reference: &mut dyn Renderer,
    oracle: Option<(Method, &mut dyn Renderer)>,
    n_rounds: usize,
    warmup: usize,
    reps: usize,
    progress: &dyn Fn(String),
) -> Vec<WorkloadRow> {
    let refs: Vec<Result<render::ray_compare::Reference, String>> = ws
        .iter()
        .map(|w| render::ray_compare::Reference::trace(reference, w).map_err(|e| format!("{e:#}")))
        .collect();
    let (oracle_name, oracle_refs): (String, Vec<Option<render::ray_compare::Reference>>) =
        match oracle {
            Some((m, r)) => (
                m.name(),
                ws.iter()
                    .map(|w| {
                        progress(format!("{scene} / {view} / {} / oracle", w.workload.name()));
                        render::ray_compare::Reference::trace(r, w)
                            .map_err(|e| {
                                // the rows say so too: their oracle column stays empty
                                eprintln!(
                                    "{scene} / {view} / {}: the oracle failed: {e:#}",
                                    w.workload.name()
                                )
                            })
                            .ok()
                    })
                    .collect(),
            ),
            None => (String::new(), ws.iter().map(|_| None).collect()),
        };
    // Validation: one trace each, timed by the wall clock to size the rounds.
    let mut rows = Vec::new();
    let mut tasks: Vec<(usize, usize, usize, f64)> = Vec::new(); // (caster, workload, row, frame ms)
    for (c, caster) in casters.iter_mut().enumerate() {
        for (k, w) in ws.iter().enumerate() {
            progress(format!(
                "{scene} / {view} / {} / {} (validate)",
                w.workload.name(),
                caster.method.name()
            ));
            let mut row = WorkloadRow {
                scene: scene.into(),
                view: view.into(),
                workload: w.workload.name().into(),
                query: w.query.name().into(),
                method: caster.method.name(),
                gpu: caster.method.is_gpu(),
                rays: w.len(),
                build_ms: caster.renderer.build_info().build_ms,
                ..Default::default()
            };
            let t0 = std::time::Instant::now();
            let outcome = refs[k]
                .as_ref()
                .map_err(|e| anyhow::anyhow!("the reference failed: {e}"))
                .and_then(|rf| render::ray_compare::validate_with(caster.renderer, rf, w));
            let frame_ms = t0.elapsed().as_secs_f64() * 1e3;
            match outcome {
                Ok((cmp, got)) => {
                    row.status = RowStatus::Ok;
                    (row.errors, row.errors_at_edges, row.ties) = counts(&cmp);
                    row.self_intersections = cmp.self_intersections;
                    row.reference_self_intersections = cmp.reference_self_intersections;
                    row.oracle = oracle_refs[k].as_ref().and_then(|o| {
                        let c = render::ray_compare::compare_answers(w, &got, o).ok()?;
                        let (errors, errors_at_edges, ties) = counts(&c);
                        Some(WorkloadOracle {
                            oracle: oracle_name.clone(),
                            errors,
                            errors_at_edges,
                            ties,
                        })
                    });
                    tasks.push((c, k, rows.len(), frame_ms));
                }
                Err(e) => row.status = RowStatus::of_error(&e),
            }
            rows.push(row);
        }
    }
    // Timing rounds over the (caster, workload) pairs, rotated per round.
    let mut samples: Vec<rounds::RoundSamples> = vec![Default::default(); tasks.len()];
    for round in 0..n_rounds {
        for t in rounds::order(tasks.len(), round, n_rounds) {
            let (c, k, row, frame_ms) = tasks[t];
            if !rows[row].ok() {
                continue;
            }
            let w = &ws[k];
            progress(format!(
                "{scene} / {view} / {} / {} (round {}/{n_rounds})",
                w.workload.name(),
                casters[c].method.name(),
                round + 1
            ));
            let (warm, n) = rounds::frames_per_round(frame_ms, warmup, reps);
            match casters[c].renderer.time_trace(&w.rays, w.query, warm, n) {
                Ok(tm) => samples[t].push(&tm, clock_name(tm.clock)),
                Err(e) => rows[row].status = RowStatus::of_error(&e),
            }
        }
    }
    for (t, &(_, _, row, _)) in tasks.iter().enumerate() {
        let r = &mut rows[row];
        let s = &samples[t];
        if !r.ok() {
            continue;
        }
        if s.render_ms.is_empty() {
            r.status = RowStatus::Failed("no timing round finished (interrupted)".into());
            continue;
        }
        let m = s.round_medians();
        r.median_ms = rounds::median_of_medians(&m);
        r.round_spread = rounds::spread(&m);
        r.round_medians_ms = m;
        r.clock = s.clock.clone();
        r.gpu_clock_mhz = render::gpu::timing::median(&s.clock_mhz);
        r.discarded_samples = s.discarded;
        if r.median_ms > 0.0 {
            r.mrays_per_s = r.rays as f64 / (r.median_ms * 1e3);
        }
    }
    rows
}

fn clock_name(c: render::renderer::Clock) -> &'static str {
    match c {
        render::renderer::Clock::Wall => "wall",
        render::renderer::Clock::GpuTimestamp => "gpu-timestamp",
        render::renderer::Clock::WallSubmitWait => "wall-submit-wait",
    }
}

/// The workloads of a report (`--workloads`), primary included or not.
pub fn parse_workloads(list: &[String]) -> Result<Vec<Workload>> {
    if list.is_empty() {
        return Ok(Workload::ALL.to_vec());
    }
    list.iter().map(|s| Workload::parse(s.trim())).collect()
}

/// The methods traced on the workloads (`--workload-methods`), those of the report's
/// method list only, rasterizers refused.
pub fn parse_methods(list: &[String], report_methods: &[Method]) -> Result<Vec<Method>> {
    let names: Vec<String> = if list.is_empty() {
        DEFAULT_METHODS.iter().map(|s| s.to_string()).collect()
    } else {
        list.to_vec()
    };
    let mut out = Vec::new();
    for n in &names {
        let m = Method::parse(n.trim())?;
        if m.serves_primary_only() {
            anyhow::bail!(
                "--workload-methods {}: a rasterizer serves primary rays only (its primary figures are the main rows)",
                m.name()
            );
        }
        if report_methods.contains(&m) {
            out.push(m);
        }
    }
    Ok(out)
}

/// Primary over a secondary workload's Mrays/s, per method, scene and view: the
/// coherence gap the literature measures (Aila & Laine 2009: primary 1.8-3.3x diffuse).
pub fn coherence_ratio(
    rows: &[WorkloadRow],
    scene: &str,
    view: &str,
    method: &str,
    other: &str,
) -> Option<f64> {
    let get = |w: &str| {
        rows.iter()
            .find(|r| {
                r.scene == scene
                    && r.view == view
                    && r.method == method
                    && r.workload == w
                    && r.ok()
            })
            .map(|r| r.mrays_per_s)
            .filter(|x| *x > 0.0)
    };
    Some(get("primary")? / get(other)?)
}

//! `bench report`: every scene x view x method rendered, validated against Embree and
//! timed; written as REPORT.md, results.json, results.csv, images and plots.
//!
//! The stage plan (`render::plan`): per scene and view the analysis and plan are made
//! once, before any method runs (their time is `PlanRow::analysis_ms`, never a render
//! time). Each method is prepared once per scene with the base view's plan
//! (`Method::prepare_with`) and given each view's plan by `Renderer::set_plan` before
//! that view is rendered and timed. With `--plan both` (the default) every row runs
//! twice on the same renderer: plan on (the main figures) and, after `set_plan(None)`,
//! plan off (`Row::plan_off`, with the pixels whose bits differ between the two). After
//! a scene's rows, `auto`'s pick for each view, among the GPU methods and among the CPU
//! methods, is set against the fastest measured candidate (`PlanRow::auto`).

pub mod machine;
pub mod markdown;
pub mod plots;
pub mod results;
pub mod scale;
pub mod views;

use crate::progress::Progress;
use anyhow::{Context, Result};
use render::{camera_for, compare, load_scene, Method, View};
use results::{Results, Row, SweepPoint};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

#[derive(clap::Args, Clone, Debug)]
pub struct ReportArgs {
    /// Comma-separated scenes. Default: cornell, dragon, elephant, bunny_70k,
    /// teapot_in_stadium when the assets folder is found; else cornell and built-in
    /// stand-ins of similar size (sphere:100000 for the dragon, knot:40000 for the elephant).
    #[arg(long, value_delimiter = ',')]
    pub scenes: Vec<String>,
    /// Comma-separated methods (default: every registered method).
    #[arg(long, value_delimiter = ',')]
    pub methods: Vec<String>,
    /// Image size WxH. Default: 1920x1080 on a real GPU; on a CPU-emulated adapter a
    /// smaller report that finishes in about 10 minutes on 2 cores (its first line says so).
    #[arg(long)]
    pub size: Option<String>,
    /// Timed runs per row (after the warm-up runs).
    #[arg(long, default_value_t = 7)]
    pub reps: usize,
    /// Untimed warm-up runs per row.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// Output folder.
    #[arg(long, default_value = "reports/latest")]
    pub out: PathBuf,
    /// Smoke test: 320x180, 2 reps, 1 warm-up, small scaling sweep (what CI runs).
    #[arg(long)]
    pub quick: bool,
    /// Brute-force rows whose work (triangles x pixels) exceeds this are skipped, and say
    /// so, on CPUs (and CPU-emulated GPUs such as lavapipe). 0 = never skip.
    #[arg(long, default_value_t = 3e8)]
    pub max_brute_work: f64,
    /// Leave out the stress cases (render::stress; see `bench stress`).
    #[arg(long)]
    pub no_stress: bool,
    /// Image size of the stress cases.
    #[arg(long, default_value = "160x120")]
    pub stress_size: String,
    /// Largest sphere of the scaling sweep (triangles; the sweep is 10^3, 10^4, ... up to it).
    #[arg(long, default_value_t = 1_000_000)]
    pub sweep_max: usize,
    /// Stage plan: `on` (renderers leave out what the scene and view do not need),
    /// `off` (every stage), or `both` (main figures plan on, each row timed again plan
    /// off, and the two HitBuffers compared bit for bit).
    #[arg(long, default_value = "both")]
    pub plan: String,
    /// More views for every scene, besides base, zoom50 and the scene's shipped camera file.
    #[command(flatten)]
    pub cam: crate::camera_flags::CameraFlags,
}

struct SceneSpec {
    spec: String,
    label: String,
}

fn default_scenes(assets: Option<&Path>) -> Vec<SceneSpec> {
    let s = |spec: &str, label: &str| SceneSpec {
        spec: spec.into(),
        label: label.into(),
    };
    if render::scene::find_assets(assets).is_some() {
        vec![
            s("cornell", "Cornell box (32 triangles)"),
            s("dragon", "Stanford dragon (100,000 triangles)"),
            s(
                "elephant",
                "elephant (40,022 triangles; the seed's had 84,698)",
            ),
            s("bunny_70k", "Stanford bunny (69,666 triangles)"),
            s(
                "teapot_in_stadium",
                "teapot in a stadium (12,970 triangles)",
            ),
        ]
        .into_iter()
        .chain(monastery_if_present(assets))
        .collect()
    } else {
        vec![
            s("cornell", "Cornell box (32 triangles)"),
            s(
                "sphere:100000",
                "built-in stand-in for the dragon: sphere:100000",
            ),
            s(
                "knot:40000",
                "built-in stand-in for the elephant: knot:40000",
            ),
        ]
    }
}

/// The monastery, an architectural scene seen from outside and from its courtyard
/// (`assets/cameras/samurai_monastry.json`), when its file is in the assets folder.
fn monastery_if_present(assets: Option<&Path>) -> Option<SceneSpec> {
    let dir = render::scene::find_assets(assets)?;
    dir.join("samurai_monastry.obj")
        .is_file()
        .then(|| SceneSpec {
            spec: "samurai_monastry".into(),
            label: "samurai monastery (124,789 triangles; outside and courtyard views)".into(),
        })
}

fn family(m: &Method) -> &'static str {
    let n = m.name();
    if n == "embree" {
        "reference"
    } else if n == "auto" {
        "auto"
    } else if n.contains("raster") {
        "rasterizer"
    } else {
        "ray caster"
    }
}

fn is_reference(m: &Method) -> bool {
    matches!(m, Method::Embree | Method::CpuCastBruteF64)
}

fn is_brute(m: &Method) -> bool {
    m.name().contains(":brute")
}

pub fn run(args: &ReportArgs, assets: Option<&Path>, command: String) -> Result<()> {
    let mut a = args.clone();
    let size = a.size.as_deref().map(crate::cli::parse_size).transpose()?;
    let gpu_is_cpu = render::gpu::GpuContext::shared()
        .map(|c| c.is_cpu_emulated())
        .unwrap_or(true);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let sc = scale::choose(size, a.quick, gpu_is_cpu, threads);
    if let Some((reps, warmup)) = sc.reps_warmup {
        (a.reps, a.warmup) = (reps, warmup);
    }
    if let Some(m) = sc.sweep_max {
        a.sweep_max = a.sweep_max.min(m);
    }
    let (w, h) = (sc.width, sc.height);
    // A bad --cameras file or --eye is refused before anything runs.
    a.cam.request(None).file_views()?;
    a.cam.request(None).free_view()?;
    let (plan_main, plan_both) = match a.plan.as_str() {
        "both" => (true, true),
        "on" => (true, false),
        "off" => (false, false),
        p => anyhow::bail!("--plan '{p}': expected on, off or both"),
    };
    let scenes: Vec<SceneSpec> = if a.scenes.is_empty() {
        default_scenes(assets)
    } else {
        a.scenes
            .iter()
            .map(|s| SceneSpec {
                spec: s.clone(),
                label: s.clone(),
            })
            .collect()
    };
    let methods: Vec<Method> = if a.methods.is_empty() {
        Method::all()
    } else {
        a.methods
            .iter()
            .map(|m| Method::parse(m))
            .collect::<Result<_>>()?
    };
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupted: finishing the current row, then writing the results gathered so far (Ctrl-C again to quit at once)");
    });
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the output folder", a.out.display()))?;
    let machine = machine::describe();
    // The first line of output: the size and how it was chosen, then the machine.
    let runs = match sc.reps_warmup {
        Some(_) => String::new(), // the note names them
        None => format!("; {} runs after {} warm-up per row", a.reps, a.warmup),
    };
    eprintln!(
        "report: {}{runs}; CPU {} ({} threads); GPU {}",
        sc.note, machine.cpu, machine.cpu_threads, machine.gpu_adapter
    );
    if gpu_is_cpu && (w, h) == scale::FULL {
        eprintln!("note: the GPU methods run on a CPU-emulated adapter here; at {w}x{h} the report takes hours (leave out --size for the 10-minute report)");
    }

    let mut res = Results {
        command,
        machine,
        width: w,
        height: h,
        reps: a.reps,
        warmup: a.warmup,
        scale_note: sc.note.clone(),
        ..Default::default()
    };
    let pb = Progress::new(progress_steps(&a, scenes.len(), &methods));
    let img_dir = a.out.join("images");
    std::fs::create_dir_all(&img_dir)?;

    'scenes: for sc in &scenes {
        let scene = load_scene(&sc.spec, assets)?;
        pb.println(scene.summary());
        let cams: Vec<(String, render::Camera)> = views::report_views(&scene, &a, w, h)?;
        // The analysis and plan of each view, once, before any method runs.
        let mut analyses = Vec::new();
        let mut plans = Vec::new();
        for (v, c) in &cams {
            let t0 = std::time::Instant::now();
            let an = render::analysis::SceneAnalysis::of(&scene, c);
            let plan = render::analysis::StagePlan::from(&an);
            let analysis_ms = t0.elapsed().as_secs_f64() * 1e3;
            res.plans.push(results::PlanRow {
                scene: scene.name.clone(),
                view: v.clone(),
                analysis: an.summary(),
                plan: plan.explain(),
                stage_plan: Some(plan.clone()),
                analysis_ms,
                auto: Vec::new(),
            });
            analyses.push(an);
            plans.push(plan);
        }
        // The plan of view i for the main run (None: plan off).
        let main_plan = |i: usize| plan_main.then(|| &plans[i]);
        let mut embree = Method::Embree.prepare(&scene)?;
        let refs: Vec<render::HitBuffer> = cams
            .iter()
            .map(|(_, c)| embree.render(c))
            .collect::<Result<_>>()?;
        drop(embree);
        let tris = scene.triangles();
        for (i, (v, c)) in cams.iter().enumerate() {
            if v == "base" || !View::ALL.iter().any(|b| b.name() == v) {
                render::hitbuffer::save_png(
                    &render::hitbuffer::shade(&refs[i], &tris, c.forward),
                    &img_dir.join(format!(
                        "{}_{}_embree.png",
                        file_safe(&scene.name),
                        file_safe(v)
                    )),
                )?;
            }
        }
        for m in &methods {
            if INTERRUPTED.load(Ordering::SeqCst) {
                res.interrupted = true;
                break 'scenes;
            }
            pb.set_message(format!("{} / {}", scene.name, m.name()));
            let base_row = |view: &str| Row {
                scene: scene.name.clone(),
                scene_label: sc.label.clone(),
                triangles: scene.triangle_count(),
                view: view.into(),
                width: w,
                height: h,
                method: m.name(),
                family: family(m).into(),
                gpu: m.is_gpu(),
                reps: a.reps,
                ..Default::default()
            };
            let work = scene.triangle_count() as f64 * (w * h) as f64;
            if is_brute(m)
                && a.max_brute_work > 0.0
                && work > a.max_brute_work
                && (!m.is_gpu() || gpu_is_cpu)
            {
                for (v, _) in &cams {
                    let mut r = base_row(v);
                    r.status = format!("skipped: brute force would test {:.1e} ray/triangle pairs per frame on a CPU (over --max-brute-work {:.0e})", work, a.max_brute_work);
                    res.rows.push(r);
                }
                pb.inc(1);
                continue;
            }
            let mut prepared = match m.prepare_with(&scene, main_plan(0)) {
                Ok(p) => p,
                Err(e) => {
                    for (v, _) in &cams {
                        let mut r = base_row(v);
                        r.status = format!("failed: {e:#}");
                        res.rows.push(r);
                    }
                    pb.println(format!("{} on {}: {e:#}", m.name(), scene.name));
                    pb.inc(1);
                    continue;
                }
            };
            for (i, (v, cam)) in cams.iter().enumerate() {
                let mut r = base_row(v);
                r.plan = if plan_main { "on" } else { "off" }.into();
                let outcome = (|| -> Result<()> {
                    prepared.set_plan(main_plan(i))?;
                    let info = prepared.build_info();
                    r.build_ms = info.build_ms;
                    r.upload_ms = info.upload_ms;
                    r.structure_bytes = info.structure_bytes;
                    if let Some(s) = &info.stats {
                        r.nodes = s.nodes;
                        r.max_leaf_depth = s.max_leaf_depth;
                        r.sah_cost = s.sah_cost;
                    }
                    r.notes = info.notes.clone();
                    let hb = prepared.render(cam)?;
                    let c = compare(&hb, &refs[i]);
                    r.coverage = hb.coverage();
                    r.non_finite = hb.non_finite();
                    r.errors = c.errors;
                    r.errors_hit_vs_miss = c.errors_hit_vs_miss;
                    r.errors_at_edges = c.errors_at_edges;
                    r.depth_ties = c.depth_ties;
                    r.edge_ties = c.edge_ties;
                    r.max_rel_t_err = c.max_rel_t_err;
                    r.rms_rel_t_err = c.rms_rel_t_err;
                    r.plan_use = Some(prepared.plan_use());
                    if v == "base" && c.errors + c.ties() > 0 {
                        let p = img_dir.join(format!(
                            "{}_{}_{}_diff.png",
                            file_safe(&scene.name),
                            v,
                            file_safe(&m.name())
                        ));
                        render::hitbuffer::save_png(
                            &render::hitbuffer::diff_image(&hb, &refs[i]),
                            &p,
                        )?;
                    }
                    let t = prepared.time(cam, a.warmup, a.reps)?;
                    let (med, min, max, iqr) = results::summary(&t.render_ms);
                    r.clock = clock_name(t.clock).into();
                    r.render_median_ms = med;
                    r.render_min_ms = min;
                    r.render_max_ms = max;
                    r.render_iqr_ms = iqr;
                    r.wall_median_ms = results::summary(&t.wall_ms).0;
                    // Notes again after timing: GPU rasterizers add their per-stage medians
                    // and `auto` its pick for this camera.
                    r.notes = prepared.build_info().notes;
                    if med > 0.0 {
                        r.fps = 1e3 / med;
                        r.mrays_per_s = (w * h) as f64 / med / 1e3;
                        r.mtris_per_s = scene.triangle_count() as f64 / med / 1e3;
                    }
                    // The references (Embree, the f64 oracle) run every stage anyway.
                    if plan_both && !is_reference(m) {
                        r.plan_off = Some(plan_off_run(prepared.as_mut(), cam, &hb, &a));
                    }
                    Ok(())
                })();
                r.status = match outcome {
                    Ok(()) => "ok".into(),
                    Err(e) => format!("failed: {e:#}"),
                };
                res.rows.push(r);
            }
            pb.inc(1);
        }
        for (i, (v, _)) in cams.iter().enumerate() {
            let autos = auto_picks(&res.rows, &scene.name, v, &analyses[i]);
            if let Some(p) = res
                .plans
                .iter_mut()
                .find(|p| p.scene == scene.name && p.view == *v)
            {
                p.auto = autos;
            }
        }
    }
    if !res.interrupted {
        res.sweep = sweep(&a, &methods, w, h, &pb, plan_main)?;
        res.interrupted = INTERRUPTED.load(Ordering::SeqCst);
    }
    if !res.interrupted && !a.no_stress {
        let (sw, sh) = crate::cli::parse_size(&a.stress_size)?;
        res.stress_size = a.stress_size.clone();
        for case in render::stress::cases(sw, sh) {
            if INTERRUPTED.load(Ordering::SeqCst) {
                res.interrupted = true;
                break;
            }
            pb.set_message(format!("stress {}", case.name));
            res.stress.extend(render::stress::run_case(&case, &methods));
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    write_all(&res, &a.out)?;
    println!("{}", markdown::headline(&res));
    eprintln!(
        "wrote {} ({} elapsed)",
        a.out.join("REPORT.md").display(),
        crate::progress::fmt_duration(pb.elapsed())
    );
    Ok(())
}

/// Steps of the progress display: one per scene and method, per sweep point, and per
/// stress case.
fn progress_steps(a: &ReportArgs, scenes: usize, methods: &[Method]) -> u64 {
    let mut sweep_levels = 0;
    let mut n = 1000usize;
    while n <= a.sweep_max {
        sweep_levels += 1;
        n *= 10;
    }
    let sweep_methods = methods
        .iter()
        .filter(|m| SWEEP_METHODS.contains(&m.name().as_str()))
        .count();
    let stress = if a.no_stress {
        0
    } else {
        render::stress::case_names().len()
    };
    (scenes * methods.len() + sweep_levels * sweep_methods + stress) as u64
}

/// Methods of the scaling sweep: the reference and the fastest-expected of each family.
const SWEEP_METHODS: [&str; 8] = [
    "embree",
    "cpu-cast:bvh",
    "cpu-raster",
    "gpu-cast:bvh",
    "gpu-cast:kdtree",
    "gpu-cast:octree",
    "gpu-raster-tiled",
    "hw-raster",
];

fn sweep(
    a: &ReportArgs,
    methods: &[Method],
    w: u32,
    h: u32,
    pb: &Progress,
    plan_on: bool,
) -> Result<Vec<SweepPoint>> {
    let mut out = Vec::new();
    let mut n = 1000usize;
    let chosen: Vec<Method> = methods
        .iter()
        .copied()
        .filter(|m| SWEEP_METHODS.contains(&m.name().as_str()))
        .collect();
    while n <= a.sweep_max {
        let scene = render::builtin::sphere(n);
        let cam = camera_for(&scene, View::Base, w, h);
        let reference = Method::Embree.prepare(&scene)?.render(&cam)?;
        let plan = plan_on.then(|| render::analysis::StagePlan::of(&scene, &cam));
        for m in &chosen {
            if INTERRUPTED.load(Ordering::SeqCst) {
                return Ok(out);
            }
            pb.set_message(format!("sweep {} / {}", scene.name, m.name()));
            let mut p = match m.prepare_with(&scene, plan.as_ref()) {
                Ok(p) => p,
                Err(e) => {
                    pb.println(format!("sweep: {} on {}: {e:#}", m.name(), scene.name));
                    pb.inc(1);
                    continue;
                }
            };
            let build_ms = p.build_info().build_ms;
            let hb = p.render(&cam)?;
            let errors = compare(&hb, &reference).errors;
            let t = p.time(&cam, a.warmup, a.reps.min(5))?;
            out.push(SweepPoint {
                method: m.name(),
                scene: scene.name.clone(),
                triangles: scene.triangle_count(),
                render_median_ms: results::summary(&t.render_ms).0,
                build_ms,
                errors,
            });
            pb.inc(1);
        }
        n *= 10;
    }
    Ok(out)
}

fn clock_name(c: render::methods::Clock) -> &'static str {
    match c {
        render::methods::Clock::Wall => "wall",
        render::methods::Clock::GpuTimestamp => "gpu-timestamp",
        render::methods::Clock::WallSubmitWait => "wall-submit-wait",
    }
}

/// The row's second run on the same renderer with the plan off: render (compared bit
/// for bit with the plan-on HitBuffer `on`) and time.
fn plan_off_run(
    r: &mut dyn render::Renderer,
    cam: &render::Camera,
    on: &render::HitBuffer,
    a: &ReportArgs,
) -> results::PlanOffRun {
    let mut p = results::PlanOffRun::default();
    let outcome = (|| -> Result<()> {
        r.set_plan(None)?;
        p.build_ms = r.build_info().build_ms;
        let hb = r.render(cam)?;
        p.differing_pixels = hb.bit_differences(on);
        let t = r.time(cam, a.warmup, a.reps)?;
        p.clock = clock_name(t.clock).into();
        let (med, _, _, iqr) = results::summary(&t.render_ms);
        p.render_median_ms = med;
        p.render_iqr_ms = iqr;
        p.wall_median_ms = results::summary(&t.wall_ms).0;
        Ok(())
    })();
    p.status = match outcome {
        Ok(()) => "ok".into(),
        Err(e) => format!("failed: {e:#}"),
    };
    p
}

/// `auto`'s pick for one scene and view among the GPU and among the CPU candidates of
/// the shipped cost model, each against the fastest candidate measured in `rows`.
fn auto_picks(
    rows: &[Row],
    scene: &str,
    view: &str,
    an: &render::analysis::SceneAnalysis,
) -> Vec<results::AutoPick> {
    let model = render::analysis::CostModel::shipped();
    let gpu_here = render::auto::uses_gpu();
    let row = |m: &str| {
        rows.iter()
            .find(|r| r.scene == scene && r.view == view && r.method == m && r.ok())
    };
    let mut out = Vec::new();
    for gpu in [true, false] {
        let pred = render::auto::predictions(&model, an, gpu);
        let Some(&(pick, predicted_ms)) = pred.first() else {
            continue;
        };
        let used_here = gpu == gpu_here;
        let auto_row_ms = row("auto")
            .filter(|_| used_here)
            .map(|r| r.render_median_ms);
        let pick_ms = row(&pick.name()).map(|r| r.render_median_ms);
        let measured: Vec<(String, f64)> = pred
            .iter()
            .filter_map(|(m, _)| row(&m.name()).map(|r| (m.name(), r.render_median_ms)))
            .collect();
        let best = measured.iter().min_by(|x, y| x.1.total_cmp(&y.1)).cloned();
        let regret_pct = match (pick_ms, &best) {
            (Some(p), Some((_, b))) if *b > 0.0 => Some((p - b) / b * 100.0),
            _ => None,
        };
        out.push(results::AutoPick {
            pool: if gpu { "gpu" } else { "cpu" }.into(),
            used_here,
            pick: pick.name(),
            predicted_ms,
            pick_ms,
            auto_row_ms,
            best: best.as_ref().map(|b| b.0.clone()).unwrap_or_default(),
            best_ms: best.map(|b| b.1),
            regret_pct,
            candidates: pred.len(),
            measured: measured.len(),
        });
    }
    out
}

pub fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

pub fn write_all(res: &Results, out: &Path) -> Result<()> {
    std::fs::write(out.join("results.json"), serde_json::to_string_pretty(res)?)?;
    std::fs::write(out.join("results.csv"), results::to_csv(&res.rows))?;
    let plot_dir = out.join("plots");
    std::fs::create_dir_all(&plot_dir)?;
    let plots = plots::draw_all(res, &plot_dir);
    let plots = match plots {
        Ok(p) => p,
        Err(e) => {
            eprintln!("plots not drawn: {e:#}");
            Vec::new()
        }
    };
    std::fs::write(out.join("REPORT.md"), markdown::report(res, &plots))?;
    Ok(())
}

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

pub mod labels;
pub mod machine;
pub mod markdown;
pub mod oracle;
pub mod plot_workloads;
pub mod plots;
pub mod results;
pub mod rounds;
pub mod row_status;
pub mod scale;
pub mod stress_tables;
pub mod views;
pub mod workload_rows;
pub mod workload_section;

use crate::progress::Progress;
use anyhow::{Context, Result};
use render::{camera_for, compare, load_scene, Method, View};
use results::{Results, Row, SweepPoint};
use row_status::RowStatus;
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
    /// Interleaved timing rounds per scene: each round times every method once, in an
    /// order rotated from round to round; a row's figure is the median of its round
    /// medians (see `report::rounds`).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Timed runs per row and round (after the warm-up runs; rows whose frame takes
    /// long get fewer, at least one).
    #[arg(long, default_value_t = 3)]
    pub reps: usize,
    /// Untimed warm-up runs per row and round.
    #[arg(long, default_value_t = 1)]
    pub warmup: usize,
    /// Output folder.
    #[arg(long, default_value = "reports/latest")]
    pub out: PathBuf,
    /// Smoke test: 320x180, 2 rounds of 2 reps after 1 warm-up, small scaling sweep (what CI runs).
    #[arg(long)]
    pub quick: bool,
    /// Brute-force rows whose work (triangles x pixels) exceeds this are skipped, and say
    /// so, on CPUs (and CPU-emulated GPUs such as lavapipe). 0 = never skip.
    #[arg(long, default_value_t = 3e8)]
    pub max_brute_work: f64,
    /// The same limit for brute force on a real GPU (0 = never skip). At the default, the
    /// Cornell box and the teapot in a stadium run and the 40k-100k meshes (0.2-1.1 s a
    /// frame on an H100 or H200) are skipped with the reason.
    #[arg(long, default_value_t = 5e10)]
    pub max_brute_work_gpu: f64,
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
    #[arg(long, default_value = "on")]
    pub plan: String,
    /// Ray workloads beyond primary rays (render::workload), comma-separated: primary,
    /// shadow, ao, diffuse, random (default: all five; `none` for none). `primary` is
    /// the main rows; the others are traced by the `--workload-methods`.
    #[arg(long, value_delimiter = ',')]
    pub workloads: Vec<String>,
    /// The ray casters traced on the secondary workloads (default: embree and the BVH,
    /// kd-tree and octrees on CPU and GPU; see report::workload_rows::DEFAULT_METHODS).
    #[arg(long, value_delimiter = ',')]
    pub workload_methods: Vec<String>,
    /// Views whose secondary workloads are traced (default: every view of the scene).
    #[arg(long, value_delimiter = ',')]
    pub workload_views: Vec<String>,
    /// Seed of the workload rays (the same rays for every method and run).
    #[arg(long, default_value_t = render::workload::DEFAULT_SEED)]
    pub workload_seed: u64,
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
    if render::scene_load::find_assets(assets).is_some() {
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
    let dir = render::scene_load::find_assets(assets)?;
    dir.join("samurai_monastry.obj")
        .is_file()
        .then(|| SceneSpec {
            spec: "samurai_monastry".into(),
            label: "samurai monastery (124,789 triangles; outside and courtyard views)".into(),
        })
}

pub fn run(args: &ReportArgs, assets: Option<&Path>, command: String) -> Result<()> {
    let mut a = args.clone();
    if a.rounds == 0 {
        anyhow::bail!("--rounds must be at least 1");
    }
    let size = a.size.as_deref().map(crate::args::parse_size).transpose()?;
    let gpu_is_cpu = render::gpu::GpuContext::shared()
        .map(|c| c.is_cpu_emulated())
        .unwrap_or(true);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let sc = scale::choose(size, a.quick, gpu_is_cpu, threads);
    if let Some((reps, warmup)) = sc.reps_warmup {
        (a.reps, a.warmup) = (reps, warmup);
        a.rounds = a.rounds.min(sc.rounds_max.unwrap_or(usize::MAX));
    }
    if let Some(m) = sc.sweep_max {
        a.sweep_max = a.sweep_max.min(m);
    }
    let (w, h) = (sc.width, sc.height);
    let scale_light = sc.light_workloads;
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
    let wl: Vec<render::workload::Workload> = if a.workloads.len() == 1 && a.workloads[0] == "none"
    {
        Vec::new()
    } else {
        workload_rows::parse_workloads(&a.workloads)?
    };
    let secondary: Vec<render::workload::Workload> = wl
        .iter()
        .copied()
        .filter(|w| *w != render::workload::Workload::Primary)
        .collect();
    let wl_methods = if wl.is_empty() {
        Vec::new()
    } else {
        let names: Vec<String> = if a.workload_methods.is_empty() && sc.light_workloads {
            scale::LIGHT_WORKLOAD_METHODS
                .iter()
                .map(|m| m.to_string())
                .collect()
        } else {
            a.workload_methods.clone()
        };
        workload_rows::parse_methods(&names, &methods)?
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
        "report: {}{runs}; {} timing rounds; CPU {} ({} threads); GPU {}",
        sc.note, a.rounds, machine.cpu, machine.cpu_threads, machine.gpu_adapter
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
        rounds: a.rounds,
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
        // The topology is the scene's, so it is computed once; each view's analysis_ms
        // counts it as well as its own pass (the cost of one plan computed alone).
        let t0 = std::time::Instant::now();
        let topology = render::analysis::MeshTopology::of(&scene);
        let topology_ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut analyses = Vec::new();
        let mut plans = Vec::new();
        for (v, c) in &cams {
            let t0 = std::time::Instant::now();
            let an = render::analysis::SceneAnalysis::of_view(&scene, &topology, c);
            let plan = render::analysis::StagePlan::from(&an);
            let analysis_ms = topology_ms + t0.elapsed().as_secs_f64() * 1e3;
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
        let oracle =
            oracle::render_views(&scene, &cams, analyses[0].closed, a.max_brute_work, &pb)?;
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
        // Phase 1, per method: prepare, and per view render once, validate against
        // Embree and write the images (no timing yet). The renderers stay prepared for
        // the timing rounds.
        let mut slots: Vec<Slot> = Vec::new();
        for m in &methods {
            if INTERRUPTED.load(Ordering::SeqCst) {
                res.interrupted = true;
                break 'scenes;
            }
            pb.set_message(format!("{} / {} (validate)", scene.name, m.name()));
            let base_row = |view: &str| Row {
                scene: scene.name.clone(),
                scene_label: sc.label.clone(),
                triangles: scene.triangle_count(),
                view: view.into(),
                width: w,
                height: h,
                method: m.name(),
                family: m.family().report_name().into(),
                gpu: m.is_gpu(),
                reps: a.reps,
                ..Default::default()
            };
            let work = scene.triangle_count() as f64 * (w * h) as f64;
            let on_cpu = !m.is_gpu() || gpu_is_cpu;
            let (limit, flag, on) = if on_cpu {
                (a.max_brute_work, "--max-brute-work", "on a CPU")
            } else {
                (a.max_brute_work_gpu, "--max-brute-work-gpu", "on the GPU")
            };
            if m.is_brute() && limit > 0.0 && work > limit {
                for (v, _) in &cams {
                    let mut r = base_row(v);
                    r.status = RowStatus::Skipped(format!("brute force would test {work:.1e} ray/triangle pairs per frame {on} (over {flag} {limit:.0e})"));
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
                        r.set_failed(&e);
                        res.rows.push(r);
                    }
                    pb.println(format!("{} on {}: {e:#}", m.name(), scene.name));
                    pb.inc(1);
                    continue;
                }
            };
            let mut slot = Slot {
                method: *m,
                rows: Vec::new(),
                frame_ms: Vec::new(),
                samples: Vec::new(),
                samples_off: Vec::new(),
                renderer: None,
            };
            for (i, (v, cam)) in cams.iter().enumerate() {
                let mut r = base_row(v);
                r.plan = if plan_main { "on" } else { "off" }.into();
                r.threads = if m.is_gpu() { 0 } else { rayon_threads() };
                let mut frame_ms = 0.0;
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
                    let t0 = std::time::Instant::now();
                    let hb = prepared.render(cam)?;
                    frame_ms = t0.elapsed().as_secs_f64() * 1e3;
                    let c = compare(&hb, &refs[i]);
                    r.oracle = Some(oracle.figures(i, &hb));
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
                    // The references (Embree, the f64 oracle) run every stage anyway.
                    if plan_both && !m.is_reference() {
                        r.plan_off = Some(plan_off_check(prepared.as_mut(), cam, &hb));
                    }
                    Ok(())
                })();
                match outcome {
                    Ok(()) => r.status = RowStatus::Ok,
                    Err(e) => r.set_failed(&e),
                }
                let ok = r.ok();
                res.rows.push(r);
                if ok {
                    slot.rows.push((i, res.rows.len() - 1));
                    slot.frame_ms.push(frame_ms);
                    slot.samples.push(rounds::RoundSamples::default());
                    slot.samples_off.push(rounds::RoundSamples::default());
                }
            }
            if !slot.rows.is_empty() {
                slot.renderer = Some(prepared);
                slots.push(slot);
            }
            pb.inc(1);
        }
        // Phase 2: the timing rounds, the methods in an order rotated per round.
        'rounds: for round in 0..a.rounds {
            for k in rounds::order(slots.len(), round, a.rounds) {
                if INTERRUPTED.load(Ordering::SeqCst) {
                    res.interrupted = true;
                    break 'rounds;
                }
                let slot = &mut slots[k];
                let Some(prepared) = slot.renderer.as_mut() else {
                    continue;
                };
                for j in 0..slot.rows.len() {
                    let (i, row) = slot.rows[j];
                    if !res.rows[row].ok() {
                        continue;
                    }
                    pb.set_message(format!(
                        "{} / {} (round {}/{})",
                        scene.name,
                        res.rows[row].method,
                        round + 1,
                        a.rounds
                    ));
                    let (warm, reps) = rounds::frames_per_round(slot.frame_ms[j], a.warmup, a.reps);
                    let cam = &cams[i].1;
                    let timed = (|| -> Result<()> {
                        prepared.set_plan(main_plan(i))?;
                        let t = prepared.time(cam, warm, reps)?;
                        slot.samples[j].push(&t, clock_name(t.clock));
                        let off_ok = res.rows[row]
                            .plan_off
                            .as_ref()
                            .is_some_and(|p| p.status.is_ok());
                        if off_ok {
                            prepared.set_plan(None)?;
                            let t = prepared.time(cam, warm, reps);
                            prepared.set_plan(main_plan(i))?;
                            match t {
                                Ok(t) => slot.samples_off[j].push(&t, clock_name(t.clock)),
                                Err(e) => {
                                    if let Some(p) = res.rows[row].plan_off.as_mut() {
                                        p.status = RowStatus::of_error(&e);
                                    }
                                }
                            }
                        }
                        Ok(())
                    })();
                    if let Err(e) = timed {
                        res.rows[row].set_failed(&e);
                    }
                }
            }
        }
        // Phase 3: each row's figures from its rounds.
        for slot in &mut slots {
            for (j, &(_, row)) in slot.rows.iter().enumerate() {
                let r = &mut res.rows[row];
                let s = &slot.samples[j];
                if !r.ok() || s.render_ms.is_empty() {
                    if r.ok() {
                        r.status =
                            RowStatus::Failed("no timing round finished (interrupted)".into());
                    }
                    continue;
                }
                fill_timing(r, s, w, h);
                if let Some(p) = slot.renderer.as_ref() {
                    // Notes again after timing: GPU rasterizers add their per-stage
                    // medians and `auto` its pick for this camera.
                    r.notes = p.build_info().notes;
                }
                let so = &slot.samples_off[j];
                if let Some(p) = r.plan_off.as_mut().filter(|p| p.status.is_ok()) {
                    let m = so.round_medians();
                    p.render_median_ms = rounds::median_of_medians(&m);
                    p.render_iqr_ms = results::summary(&so.all_render()).3;
                    p.wall_median_ms = rounds::median(&so.all_wall());
                    p.clock = so.clock.clone();
                    p.round_spread = rounds::spread(&m);
                    p.round_medians_ms = m;
                }
            }
        }
        // Phase 4: the secondary ray workloads of each view, on the prepared casters.
        if !INTERRUPTED.load(Ordering::SeqCst) && !wl_methods.is_empty() {
            // The f64 oracle of the workloads, built once per scene when a view needs it.
            let mut oracle_caster: Option<Box<dyn render::Renderer>> = None;
            for (i, (v, cam)) in cams.iter().enumerate() {
                let view = v.as_str();
                if wl.contains(&render::workload::Workload::Primary) {
                    res.workloads.extend(workload_rows::primary_rows(
                        &res.rows,
                        &wl_methods,
                        &scene.name,
                        view,
                    ));
                }
                let view_wanted = if a.workload_views.is_empty() {
                    !scale_light || view == "base"
                } else {
                    a.workload_views.iter().any(|x| x == view)
                };
                if secondary.is_empty() || !view_wanted {
                    continue;
                }
                let ws: Vec<render::workload::WorkloadRays> = secondary
                    .iter()
                    .map(|&k| {
                        render::workload::generate_from_hits(
                            &scene,
                            cam,
                            &refs[i],
                            k,
                            a.workload_seed,
                        )
                    })
                    .collect::<Result<_>>()?;
                let mut casters: Vec<workload_rows::Caster> = slots
                    .iter_mut()
                    .filter(|s| wl_methods.contains(&s.method))
                    .filter_map(|s| {
                        let method = s.method;
                        s.renderer.as_mut().map(|r| workload_rows::Caster {
                            method,
                            renderer: r.as_mut(),
                        })
                    })
                    .collect();
                let mut reference = Method::Embree.prepare(&scene)?;
                if oracle_caster.is_none() {
                    oracle_caster = Some(Method::CpuCastBvhF64.prepare(&scene)?);
                }
                let rows = workload_rows::run_view(
                    &scene.name,
                    view,
                    &ws,
                    &mut casters,
                    reference.as_mut(),
                    oracle_caster.as_mut().map(|r| {
                        (
                            Method::CpuCastBvhF64,
                            r.as_mut() as &mut dyn render::Renderer,
                        )
                    }),
                    a.rounds,
                    a.warmup,
                    a.reps,
                    &|m| pb.set_message(m),
                );
                res.workloads.extend(rows);
                // What the AO workload means, from Embree's trace, for the base view.
                if view == "base" {
                    if let Some(ao) = ws
                        .iter()
                        .find(|w| w.workload == render::workload::Workload::Ao)
                    {
                        let traced = reference.trace(&ao.rays, ao.query)?;
                        render::workload_image::workload_image(ao, &traced)
                            .save(img_dir.join(format!(
                                "{}_{}_ao.png",
                                file_safe(&scene.name),
                                view
                            )))
                            .with_context(|| {
                                format!("{}: cannot write the AO image", img_dir.display())
                            })?;
                    }
                }
                if INTERRUPTED.load(Ordering::SeqCst) {
                    res.interrupted = true;
                    break;
                }
            }
        }
        drop(slots);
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
        let (sw, sh) = crate::args::parse_size(&a.stress_size)?;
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
const SWEEP_METHODS: [&str; 9] = [
    "embree",
    "cpu-cast:bvh",
    "cpu-raster",
    "gpu-cast:bvh",
    "gpu-cast:cwbvh",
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
            // a kernel that stopped early (loops cut on lavapipe) gives no point
            let run = p
                .render(&cam)
                .and_then(|hb| Ok((hb, p.time(&cam, a.warmup, a.reps.min(5))?)));
            let (hb, t) = match run {
                Err(e) if render::gpu::status::not_run_reason(&e).is_some() => {
                    pb.println(format!(
                        "sweep: {} on {}: not run: {e}",
                        m.name(),
                        scene.name
                    ));
                    continue;
                }
                r => r?,
            };
            let errors = compare(&hb, &reference).errors;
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

fn clock_name(c: render::renderer::Clock) -> &'static str {
    match c {
        render::renderer::Clock::Wall => "wall",
        render::renderer::Clock::GpuTimestamp => "gpu-timestamp",
        render::renderer::Clock::WallSubmitWait => "wall-submit-wait",
    }
}

/// The row's second render on the same renderer with the plan off, compared bit for
/// bit with the plan-on HitBuffer `on`; its timing is taken in the rounds. The plan is
/// left off: the caller sets it again before the next frame.
fn plan_off_check(
    r: &mut dyn render::Renderer,
    cam: &render::Camera,
    on: &render::HitBuffer,
) -> results::PlanOffRun {
    let mut p = results::PlanOffRun::default();
    let outcome = (|| -> Result<()> {
        r.set_plan(None)?;
        p.build_ms = r.build_info().build_ms;
        let hb = r.render(cam)?;
        p.differing_pixels = hb.bit_differences(on);
        Ok(())
    })();
    p.status = match outcome {
        Ok(()) => RowStatus::Ok,
        Err(e) => RowStatus::of_error(&e),
    };
    p
}

/// A prepared method of one scene, kept for the timing rounds: its rows (view index,
/// row index) that validated, the frame time of each from the validation render, and
/// the samples the rounds gather (plan on, and plan off for `--plan both`).
struct Slot {
    method: Method,
    rows: Vec<(usize, usize)>,
    frame_ms: Vec<f64>,
    samples: Vec<rounds::RoundSamples>,
    samples_off: Vec<rounds::RoundSamples>,
    renderer: Option<Box<dyn render::Renderer>>,
}

/// The threads the CPU methods run on (rayon's global pool).
fn rayon_threads() -> usize {
    render::cpu_cast::threads()
}

/// A row's timing figures from its rounds: the median of the round medians, the spread,
/// min/max/IQR over every sample, the clock check.
fn fill_timing(r: &mut Row, s: &rounds::RoundSamples, w: u32, h: u32) {
    let m = s.round_medians();
    let all = s.all_render();
    let (_, min, max, iqr) = results::summary(&all);
    let med = rounds::median_of_medians(&m);
    r.clock = s.clock.clone();
    r.render_median_ms = med;
    r.render_min_ms = min;
    r.render_max_ms = max;
    r.render_iqr_ms = iqr;
    r.wall_median_ms = rounds::median(&s.all_wall());
    r.reps = all.len();
    r.round_spread = rounds::spread(&m);
    r.round_medians_ms = m;
    r.gpu_clock_mhz = render::gpu::timing::median(&s.clock_mhz);
    r.discarded_samples = s.discarded;
    r.clock_check = s.clock_check.clone();
    if med > 0.0 {
        r.fps = 1e3 / med;
        r.mrays_per_s = (w * h) as f64 / med / 1e3;
        r.mtris_per_s = r.triangles as f64 / med / 1e3;
    }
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

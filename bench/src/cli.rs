//! Subcommands: render, validate, scenes, methods, build.

use crate::args::parse_size;
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use render::workload::Workload;
use render::{compare, load_scene, Method};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "bench",
    about = "Primary-visibility methods (ray casters over octree/kd-tree/BVH, software and hardware rasterizers, Embree) rendered, validated and timed"
)]
struct Cli {
    /// Folder with the real models (dragon, elephant, ...). Default: $ACCEL_ASSETS, else ../shared/assets if it exists.
    #[arg(long, global = true)]
    assets: Option<PathBuf>,
    /// GPU adapter for the GPU methods: a case-insensitive part of its name, or `vulkan` / `gl`. Default: $ACCEL_ADAPTER, else a discrete GPU, else any.
    #[arg(long, global = true)]
    adapter: Option<String>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args, Clone)]
struct SceneArgs {
    /// Scene: cornell, sphere:N, knot:N, an asset name (dragon, elephant, bunny, bunny_70k, teapot, teapot_in_stadium, cornell_box_32tri, samurai_monastry) or a path to an .obj, .ply, .gltf or .glb file.
    #[arg(long, default_value = "cornell")]
    scene: String,
    /// A mesh file to load instead of --scene (an alias kept from when only OBJ was read).
    #[arg(long)]
    obj: Option<PathBuf>,
    /// Camera view: base (frames the bounding sphere), zoom50 (camera 50% closer), or a view of the --cameras file or of the scene's shipped camera file (assets/cameras/SCENE.json). Default: base.
    #[arg(long)]
    view: Option<String>,
    #[command(flatten)]
    cam: crate::camera_flags::CameraFlags,
    /// Image size WxH.
    #[arg(long, default_value = "1920x1080")]
    size: String,
    /// Stage plan: on (the renderer leaves out what this scene and view do not need,
    /// see render::plan) or off (every stage).
    #[arg(long, default_value = "on")]
    plan: String,
    /// Rays: primary (the camera's), or shadow, ao, diffuse, random (a ray buffer
    /// generated from Embree's primary hits; ray casters and embree only).
    #[arg(long, default_value = "primary")]
    workload: String,
    /// Seed of the ray generation of --workload.
    #[arg(long, default_value_t = render::workload::DEFAULT_SEED)]
    seed: u64,
}

#[derive(Subcommand)]
enum Cmd {
    /// Render one scene with one method and write a shaded PNG.
    Render {
        #[command(flatten)]
        s: SceneArgs,
        /// Method name (see `bench methods`).
        #[arg(long)]
        method: String,
        /// Output PNG.
        #[arg(long, default_value = "out/render.png")]
        out: PathBuf,
    },
    /// Compare a method against a reference pixel by pixel; exits 1 when there are errors.
    Validate {
        #[command(flatten)]
        s: SceneArgs,
        #[arg(long)]
        method: String,
        /// Reference method.
        #[arg(long, default_value = "embree")]
        against: String,
        /// Print the comparison as JSON.
        #[arg(long)]
        json: bool,
        /// Also write a diff image (grey same, yellow depth tie, cyan edge tie, red/magenta error).
        #[arg(long)]
        diff: Option<PathBuf>,
    },
    /// List built-in scenes and the asset models found, with triangle counts; with --scene, one scene's figures.
    Scenes {
        /// One scene (as for render): print its triangles, vertices, bounds, zero-area triangles and skipped faces.
        #[arg(long)]
        scene: Option<String>,
        /// With --scene: print them as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List every registered method name, one per line.
    Methods,
    /// The benchmark report: every scene x view x method timed and validated against Embree.
    Report(crate::report::ReportArgs),
    /// Stress cases (huge offsets, slivers, degenerate and coincident triangles, camera inside a closed mesh, axis-parallel and grazing rays, near/far extremes) for every method: errors vs the f64 oracle and Embree, leaks, NaN/inf, time.
    Stress(crate::stress::StressArgs),
    /// Compare two report runs row by row (B/A ratio per row); exits 1 when a GPU row differs by more than --tolerance.
    Repro(crate::repro::ReproArgs),
    /// Rewrite REPORT.md and the plots of a report folder from its results.json.
    Replot {
        /// The report folder (holding results.json).
        dir: PathBuf,
    },
    /// Fit the cost model of the `auto` method from a report's results.json (per method ms = a + b*triangles + c*covered_pixels) and print its quality.
    FitCostModel(crate::cost_model::FitArgs),
    /// For one scene and view, every workload (primary, shadow, ao, diffuse, random) x method: rays traced, Mrays/s, errors per ray against the reference.
    Workloads(crate::workloads::WorkloadArgs),
    /// Build every acceleration structure for a scene and print its statistics table.
    Build {
        /// Scene (as for render).
        #[arg(long, default_value = "cornell")]
        scene: String,
        /// A mesh file (.obj, .ply, .gltf, .glb) to load instead of --scene.
        #[arg(long)]
        obj: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Only these rows after Embree's, comma-separated (e.g. bvh:fast,kdtree); default:
        /// every structure. `bench build --structures help` lists the names.
        #[arg(long, value_delimiter = ',')]
        structures: Vec<String>,
        /// Time each row's first build. By default every row (Embree's too) is timed on
        /// its second build, after an untimed one, so no row pays for memory that the
        /// rows before it leave faulted in.
        #[arg(long)]
        cold: bool,
    },
}

fn scene_of(s: &SceneArgs, assets: Option<&std::path::Path>) -> Result<render::Scene> {
    Ok(match &s.obj {
        Some(p) => render::scene_load::load_file(p, &file_stem(p))?,
        None => load_scene(&s.scene, assets)?,
    })
}

fn file_stem(p: &std::path::Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mesh".into())
}

/// The stage plan of the scene and camera when `--plan on` (computed before any
/// render), else `None`.
fn plan_of(
    s: &SceneArgs,
    scene: &render::Scene,
    cam: &render::Camera,
) -> Result<Option<render::analysis::StagePlan>> {
    Ok(match render::plan::PlanMode::parse(&s.plan)? {
        render::plan::PlanMode::On => Some(render::analysis::StagePlan::of(scene, cam)),
        render::plan::PlanMode::Off => None,
    })
}

/// The one view of `render` / `validate` (`render::camera_spec::CameraRequest::select`).
fn view_of(s: &SceneArgs, scene: &render::Scene) -> Result<render::camera_spec::NamedView> {
    Ok(s.cam.request(s.view.clone()).select(&scene.name)?)
}

pub fn run() -> Result<()> {
    let cli = Cli::parse();
    render::gpu::context::set_adapter_filter(cli.adapter.clone());
    let assets = cli.assets.as_deref();
    match cli.cmd {
        Cmd::Build {
            scene,
            obj,
            json,
            structures,
            cold,
        } => {
            if structures.iter().any(|s| s == "help") {
                println!("{}", crate::build_table::structure_names().join("\n"));
                return Ok(());
            }
            // (a trailing comma gives an empty name: ignored; unknown names refused
            // before a scene of 10^7 triangles is made)
            let structures: Vec<String> =
                structures.into_iter().filter(|s| !s.is_empty()).collect();
            crate::build_table::check_names(&structures)?;
            let scene = match &obj {
                Some(p) => render::scene_load::load_file(p, &file_stem(p))?,
                None => load_scene(&scene, assets)?,
            };
            eprintln!("{}", scene.summary());
            crate::build_table::print(&scene, json, &structures, !cold)?;
        }
        Cmd::Report(args) => {
            let command = std::env::args()
                .map(|a| if a.contains(' ') { format!("'{a}'") } else { a })
                .collect::<Vec<_>>()
                .join(" ");
            crate::report::run(&args, assets, command)?;
        }
        Cmd::Stress(args) => crate::stress::run(&args)?,
        Cmd::Repro(args) => {
            if !crate::repro::run(&args)? {
                std::process::exit(1);
            }
        }
        Cmd::Workloads(args) => crate::workloads::run(&args, assets)?,
        Cmd::FitCostModel(args) => crate::cost_model::run(&args)?,
        Cmd::Replot { dir } => {
            let path = dir.join("results.json");
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            let res: crate::report::results::Results = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a results file", path.display()))?;
            crate::report::write_all(&res, &dir)?;
            eprintln!(
                "rewrote {} from {}",
                dir.join("REPORT.md").display(),
                path.display()
            );
        }
        Cmd::Methods => {
            for m in Method::all() {
                println!("{}", m.name());
            }
        }
        Cmd::Scenes {
            scene: Some(spec),
            json,
        } => {
            let scene = load_scene(&spec, assets)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&scene.info())?);
            } else {
                println!("{}", scene.summary());
            }
        }
        Cmd::Scenes { scene: None, json } => {
            if json {
                bail!("--json needs --scene S (one scene's figures)");
            }
            println!("built-in:");
            for spec in ["cornell", "sphere:100000", "knot:100000"] {
                let s = load_scene(spec, None)?;
                println!(
                    "  {:<22} {:>9} triangles   (sphere:N and knot:N take any N up to 10000000)",
                    spec,
                    s.triangle_count()
                );
            }
            match render::scene_load::find_assets(assets) {
                Some(dir) => {
                    println!("assets in {}:", dir.display());
                    for (name, file) in render::scene_load::ASSET_MODELS {
                        match render::scene_load::load_file(&dir.join(file), name) {
                            Ok(s) => println!(
                                "  {:<22} {:>9} triangles   {}",
                                name,
                                s.triangle_count(),
                                file
                            ),
                            Err(e) => println!("  {:<22} unavailable: {e}", name),
                        }
                    }
                }
                None => println!("assets: none found (give --assets DIR or set ACCEL_ASSETS)"),
            }
        }
        Cmd::Render { s, method, out } => {
            let scene = scene_of(&s, assets)?;
            let (w, h) = parse_size(&s.size)?;
            let cam = view_of(&s, &scene)?.camera(&scene, w, h);
            let m = Method::parse(&method)?;
            eprintln!("{}", scene.summary());
            let workload = Workload::parse(&s.workload)?;
            if workload != Workload::Primary {
                return render_workload(&scene, &cam, m, workload, s.seed, &out);
            }
            let plan = plan_of(&s, &scene, &cam)?;
            let mut r = m.prepare_with(&scene, plan.as_ref())?;
            let t0 = std::time::Instant::now();
            let hb = r.render(&cam)?;
            eprintln!(
                "{}: {:.2} ms, coverage {:.1}%; {}",
                m.name(),
                t0.elapsed().as_secs_f64() * 1e3,
                hb.coverage() * 100.0,
                r.plan_use().summary()
            );
            let img = render::hitbuffer::shade(&hb, &scene.triangles(), cam.forward);
            render::hitbuffer::save_png(&img, &out)?;
            eprintln!("wrote {}", out.display());
        }
        Cmd::Validate {
            s,
            method,
            against,
            json,
            diff,
        } => {
            let scene = scene_of(&s, assets)?;
            let (w, h) = parse_size(&s.size)?;
            let view = view_of(&s, &scene)?;
            let cam = view.camera(&scene, w, h);
            eprintln!("{}", scene.summary());
            let m = Method::parse(&method)?;
            let r = Method::parse(&against)?;
            let workload = Workload::parse(&s.workload)?;
            if workload != Workload::Primary {
                return validate_workload(&scene, &cam, (m, r), workload, s.seed, json);
            }
            let plan = plan_of(&s, &scene, &cam)?;
            let mut prepared = m.prepare_with(&scene, plan.as_ref())?;
            let hb = prepared.render(&cam)?;
            eprintln!("{}: {}", m.name(), prepared.plan_use().summary());
            let reference = r.prepare(&scene)?.render(&cam)?;
            let c = compare(&hb, &reference);
            if let Some(p) = diff {
                render::hitbuffer::save_png(&render::hitbuffer::diff_image(&hb, &reference), &p)?;
            }
            if json {
                let v = serde_json::json!({
                    "scene": scene.name, "triangles": scene.triangle_count(), "view": view.name,
                    "width": w, "height": h, "method": m.name(), "against": r.name(),
                    "plan": s.plan, "plan_use": prepared.plan_use(),
                    "non_finite": hb.non_finite(), "coverage": hb.coverage(),
                    "tie_rel_t": render::hitbuffer::TIE_REL_T, "tie_edge_bary": render::hitbuffer::TIE_EDGE_BARY,
                    "comparison": c,
                });
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                println!(
                    "{} vs {} on {} ({}), {}x{}: {} pixels, {} same, {} ties ({} depth, {} edge), {} errors ({} hit/miss, {} at edges), max rel t err {:.3e}, rms {:.3e}",
                    m.name(), r.name(), scene.name, view.name, w, h, c.pixels, c.same, c.ties(), c.depth_ties, c.edge_ties,
                    c.errors, c.errors_hit_vs_miss, c.errors_at_edges, c.max_rel_t_err, c.rms_rel_t_err
                );
            }
            if c.errors > 0 || hb.non_finite() > 0 {
                std::process::exit(1);
            }
        }
    }
    Ok(())
}

fn ray_caster(m: Method, workload: Workload) -> Result<Method> {
    if m.serves_primary_only() {
        bail!(
            "{} serves primary rays only; --workload {} needs a ray caster (cpu-cast:*, gpu-cast:*) or embree",
            m.name(),
            workload.name()
        );
    }
    Ok(m)
}

/// `render --workload W` (not primary): the image of what the workload means.
fn render_workload(
    scene: &render::Scene,
    cam: &render::Camera,
    m: Method,
    workload: Workload,
    seed: u64,
    out: &std::path::Path,
) -> Result<()> {
    let m = ray_caster(m, workload)?;
    let w = render::workload::generate(scene, cam, workload, seed)?;
    let mut r = m.prepare(scene)?;
    let t0 = std::time::Instant::now();
    let traced = r.trace(&w.rays, w.query)?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let hits = (0..traced.len()).filter(|&i| traced.is_hit(i)).count();
    eprintln!(
        "{}: {} {} rays ({} query) from {} hit points in {ms:.2} ms, {hits} hit",
        m.name(),
        w.len(),
        workload.name(),
        w.query.name(),
        w.hit_points
    );
    render::hitbuffer::save_png(&render::workload_image::workload_image(&w, &traced), out)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// `validate --workload W` (not primary): per ray against the reference; exits 1 on errors.
fn validate_workload(
    scene: &render::Scene,
    cam: &render::Camera,
    (m, against): (Method, Method),
    workload: Workload,
    seed: u64,
    json: bool,
) -> Result<()> {
    let (m, against) = (ray_caster(m, workload)?, ray_caster(against, workload)?);
    let w = render::workload::generate(scene, cam, workload, seed)?;
    let mut a = m.prepare(scene)?;
    let mut r = against.prepare(scene)?;
    let (c, _) = render::ray_compare::validate(a.as_mut(), r.as_mut(), &w)?;
    if json {
        let v = serde_json::json!({
            "scene": scene.name, "triangles": scene.triangle_count(), "width": cam.width,
            "height": cam.height, "method": m.name(), "against": against.name(),
            "workload": workload.name(), "seed": seed, "hit_points": w.hit_points,
            "comparison": c,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} vs {} on {}: {}",
            m.name(),
            against.name(),
            scene.name,
            c.summary()
        );
    }
    if c.errors() > 0 {
        std::process::exit(1);
    }
    Ok(())
}

//! Subcommands: render, validate, scenes, methods, build.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use render::{camera_for, compare, load_scene, Method, View};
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
    /// Scene: cornell, sphere:N, knot:N, an asset name (dragon, elephant, bunny, bunny_70k, teapot, teapot_in_stadium, cornell_box_32tri) or a path to an .obj file.
    #[arg(long, default_value = "cornell")]
    scene: String,
    /// An OBJ file to load instead of --scene.
    #[arg(long)]
    obj: Option<PathBuf>,
    /// Camera view: base (frames the bounding sphere) or zoom50 (camera 50% closer).
    #[arg(long, default_value = "base")]
    view: String,
    /// Image size WxH.
    #[arg(long, default_value = "1920x1080")]
    size: String,
    /// Stage plan: on (the renderer leaves out what this scene and view do not need,
    /// see render::plan) or off (every stage).
    #[arg(long, default_value = "on")]
    plan: String,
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
    /// List built-in scenes and the asset models found, with triangle counts.
    Scenes,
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
    /// Build every acceleration structure for a scene and print its statistics table.
    Build {
        /// Scene (as for render).
        #[arg(long, default_value = "cornell")]
        scene: String,
        /// An OBJ file to load instead of --scene.
        #[arg(long)]
        obj: Option<PathBuf>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("--size '{s}': expected WxH, e.g. 1920x1080"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("--size '{s}': bad width"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("--size '{s}': bad height"))?;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        bail!("--size '{s}': width and height must be 1..16384");
    }
    Ok((w, h))
}

fn scene_of(s: &SceneArgs, assets: Option<&std::path::Path>) -> Result<render::Scene> {
    let spec = match &s.obj {
        Some(p) => format!("obj:{}", p.display()),
        None => s.scene.clone(),
    };
    Ok(load_scene(&spec, assets)?)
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

fn view_of(s: &SceneArgs) -> Result<View> {
    View::parse(&s.view).with_context(|| format!("--view '{}': expected base or zoom50", s.view))
}

pub fn run() -> Result<()> {
    let cli = Cli::parse();
    render::gpu::context::set_adapter_filter(cli.adapter.clone());
    let assets = cli.assets.as_deref();
    match cli.cmd {
        Cmd::Build { scene, obj, json } => {
            let spec = match &obj {
                Some(p) => format!("obj:{}", p.display()),
                None => scene,
            };
            let scene = load_scene(&spec, assets)?;
            eprintln!("{}", scene.summary());
            crate::build_table::print(&scene, json)?;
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
        Cmd::Scenes => {
            println!("built-in:");
            for spec in ["cornell", "sphere:100000", "knot:100000"] {
                let s = load_scene(spec, None)?;
                println!(
                    "  {:<22} {:>9} triangles   (sphere:N and knot:N take any N up to 10000000)",
                    spec,
                    s.triangle_count()
                );
            }
            match render::scene::find_assets(assets) {
                Some(dir) => {
                    println!("assets in {}:", dir.display());
                    for (name, file) in render::scene::ASSET_MODELS {
                        match render::scene::load_obj(&dir.join(file), name) {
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
            let cam = camera_for(&scene, view_of(&s)?, w, h);
            let m = Method::parse(&method)?;
            eprintln!("{}", scene.summary());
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
            let view = view_of(&s)?;
            let cam = camera_for(&scene, view, w, h);
            let m = Method::parse(&method)?;
            let r = Method::parse(&against)?;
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
                    "scene": scene.name, "triangles": scene.triangle_count(), "view": view.name(),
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
                    m.name(), r.name(), scene.name, view.name(), w, h, c.pixels, c.same, c.ties(), c.depth_ties, c.edge_ties,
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

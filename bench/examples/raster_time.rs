//! Times and validates `cpu-raster` and `gpu-raster-triangle` (with its per-pass split
//! and, where the adapter has 64-bit atomics, both key modes) against Embree.
//!
//! ```text
//! cargo run --release -p bench --example raster_time -- [--size 1920x1080] [--reps 7]
//!     [--scenes cornell,dragon,elephant] [--wg 1,32,64,256] [--out FILE.json]
//! ```
//! One JSON object per (scene, view, method) goes to `--out` (and a table to stdout).

mod common;

use anyhow::{Context, Result};
use render::raster::gpu_triangle::{GpuTriangleOptions, GpuTriangleRenderer, KeyMode};
use render::raster::Cull;
use render::{camera_for, compare, load_scene, Method, Renderer, View};

use common::median;

/// Image-space distance in pixels from the centre of pixel (x, y) to the nearest edge
/// line of triangle `id` projected in f64 with the f32 view-projection matrix (negative:
/// outside that edge).
fn edge_distance_px(tris: &accel::Triangles, cam: &render::Camera, id: u32, x: u32, y: u32) -> f64 {
    let m = cam.view_proj().as_dmat4();
    let p: Vec<(f64, f64)> = tris
        .verts(id as usize)
        .iter()
        .map(|v| {
            let c = m * v.as_dvec3().extend(1.0);
            (
                (c.x / c.w + 1.0) * cam.width as f64 / 2.0,
                (1.0 - c.y / c.w) * cam.height as f64 / 2.0,
            )
        })
        .collect();
    let (sx, sy) = (x as f64 + 0.5, y as f64 + 0.5);
    let area = (p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[1].1 - p[0].1) * (p[2].0 - p[0].0);
    (0..3)
        .map(|k| {
            let (a, b) = (p[(k + 1) % 3], p[(k + 2) % 3]);
            let e = (b.0 - a.0) * (sy - a.1) - (b.1 - a.1) * (sx - a.0);
            e * area.signum() / ((b.0 - a.0).hypot(b.1 - a.1))
        })
        .fold(f64::INFINITY, f64::min)
}

/// One line on an error pixel: both answers, the f64 oracle's, and how far (in pixels)
/// the pixel centre is from the edges of the two triangles.
fn explain(
    tris: &accel::Triangles,
    cam: &render::Camera,
    hb: &render::HitBuffer,
    r: &render::HitBuffer,
    x: u32,
    y: u32,
) -> String {
    let i = (y * cam.width + x) as usize;
    let oracle = render::cpu_cast::brute_f64(tris, &cam.raygen().ray(x, y));
    let dist = |id: u32| {
        if id == render::HitBuffer::NONE {
            f64::NAN
        } else {
            edge_distance_px(tris, cam, id, x, y)
        }
    };
    format!(
        "({x},{y}): method id {} t {:.7} (edge dist {:.2e} px) | embree id {} t {:.7} u {:.3e} v {:.3e} (edge dist {:.2e} px) | f64 id {} t {:.7}",
        hb.prim[i], hb.t[i], dist(hb.prim[i]), r.prim[i], r.t[i], r.u[i], r.v[i], dist(r.prim[i]), oracle.prim, oracle.t
    )
}

fn main() -> Result<()> {
    // SAFETY: first in `main`, before any other thread
    unsafe { common::allocator::keep_freed_memory() };
    let args = common::Args::from_env();
    let arg = |name: &str| args.value(name);
    let (w, h) = args.size("1920x1080")?;
    let reps: usize = args.parsed("--reps", 7)?;
    let scenes = arg("--scenes").unwrap_or_else(|| "cornell,dragon,elephant".into());
    let out = arg("--out");
    let wgs: Vec<u32> = arg("--wg")
        .map(|s| s.split(',').map(|x| x.parse()).collect::<Result<_, _>>())
        .transpose()?
        .unwrap_or_default();

    let ctx = render::gpu::GpuContext::shared()?;
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    eprintln!(
        "adapter: {}; {} CPU threads; {w}x{h}, {reps} timed runs after 2 warm-up",
        ctx.describe(),
        cpus
    );
    let mut rows = Vec::new();
    println!(
        "{:<10} {:<7} {:<34} {:>10} {:>10} {:>7} {:>6} {:>6} {:>9}  passes",
        "scene", "view", "method", "render ms", "wall ms", "errors", "dties", "eties", "fallback"
    );
    for name in scenes.split(',') {
        let scene = load_scene(name, None)?;
        let mut embree = Method::Embree.prepare(&scene)?;
        let mut methods: Vec<(String, Box<dyn Renderer>)> =
            vec![("cpu-raster".into(), Method::CpuRaster.prepare(&scene)?)];
        let tris = scene.triangles();
        let mut modes = vec![KeyMode::for_context(ctx)];
        if modes[0] == KeyMode::Atomic64 {
            modes.push(KeyMode::TwoPass32);
        }
        for m in modes {
            let g = GpuTriangleRenderer::with_options(
                &tris,
                Cull::for_scene(&scene),
                GpuTriangleOptions {
                    key_mode: Some(m),
                    ..Default::default()
                },
            )?;
            methods.push((format!("gpu-raster-triangle[{m:?}]"), Box::new(g)));
        }
        for view in View::ALL {
            let cam = camera_for(&scene, view, w, h);
            let reference = embree.render(&cam)?;
            for (label, r) in methods.iter_mut() {
                let hb = match r.render(&cam) {
                    Ok(hb) => hb,
                    Err(e) => {
                        println!(
                            "{:<10} {:<7} {:<34} failed: {e:#}",
                            scene.name,
                            view.name(),
                            label
                        );
                        rows.push(serde_json::json!({"scene": scene.name, "view": view.name(), "method": label, "error": format!("{e:#}")}));
                        continue;
                    }
                };
                let c = compare(&hb, &reference);
                let t = r.time(&cam, 2, reps)?;
                let (rm, wm) = (median(&t.render_ms), median(&t.wall_ms));
                rows.push(serde_json::json!({
                    "scene": scene.name, "triangles": scene.triangle_count(), "view": view.name(), "width": w, "height": h,
                    "method": label, "clock": format!("{:?}", t.clock), "render_ms_median": rm, "wall_ms_median": wm,
                    "render_ms": t.render_ms, "wall_ms": t.wall_ms,
                    "errors": c.errors, "depth_ties": c.depth_ties, "edge_ties": c.edge_ties, "same": c.same,
                    "reference_hits": c.reference_hits, "max_rel_t_err": c.max_rel_t_err,
                    "adapter": ctx.describe(), "cpu_threads": cpus,
                }));
                println!(
                    "{:<10} {:<7} {:<34} {:>10.3} {:>10.3} {:>7} {:>6} {:>6}",
                    scene.name,
                    view.name(),
                    label,
                    rm,
                    wm,
                    c.errors,
                    c.depth_ties,
                    c.edge_ties
                );
                for &(x, y) in &c.first_errors {
                    println!(
                        "    error pixel {}",
                        explain(&tris, &cam, &hb, &reference, x, y)
                    );
                }
            }
            // Workgroup size of the per-triangle kernel: how the few large triangles of a
            // scene share warps decides their cost.
            for &wg in &wgs {
                let mut g = GpuTriangleRenderer::with_options(
                    &tris,
                    Cull::for_scene(&scene),
                    GpuTriangleOptions {
                        workgroup: Some(wg),
                        ..Default::default()
                    },
                )?;
                match g.time(&cam, 1, reps) {
                    Ok(t) => {
                        let rm = median(&t.render_ms);
                        println!(
                            "{:<10} {:<7} {:<34} {:>10.3} {:>10.3}  passes {:?}",
                            scene.name,
                            view.name(),
                            format!("  gpu-raster-triangle wg {wg}"),
                            rm,
                            median(&t.wall_ms),
                            g.last_pass_ms
                        );
                        rows.push(serde_json::json!({"scene": scene.name, "view": view.name(), "method": "gpu-raster-triangle", "workgroup": wg, "render_ms_median": rm, "wall_ms_median": median(&t.wall_ms), "pass_ms": g.last_pass_ms}));
                    }
                    Err(e) => println!(
                        "{:<10} {:<7} wg {wg} failed: {e:#}",
                        scene.name,
                        view.name()
                    ),
                }
            }
            // Per-pass split of the GPU rasterizer (raster pass(es), resolve).
            let mut g = GpuTriangleRenderer::with_options(
                &tris,
                Cull::for_scene(&scene),
                GpuTriangleOptions::default(),
            )?;
            let Ok(hb) = g.render(&cam) else { continue };
            let fallbacks = g.last_fallbacks;
            g.time(&cam, 1, 3)?;
            println!("{:<10} {:<7} {:<34} coverage {:.3}, resolve fallbacks {fallbacks}, last pass ms {:?}", scene.name, view.name(), "  gpu-raster-triangle passes", hb.coverage(), g.last_pass_ms);
            rows.push(serde_json::json!({"scene": scene.name, "view": view.name(), "method": "gpu-raster-triangle passes", "pass_ms": g.last_pass_ms, "fallbacks": fallbacks, "coverage": hb.coverage()}));
        }
    }
    if let Some(p) = out {
        std::fs::write(&p, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("cannot write {p}"))?;
    }
    Ok(())
}

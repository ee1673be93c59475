//! `gpu-cast:bvh` against `gpu-cast:cwbvh`: GPU time per frame (timestamps
//! through `Renderer::time`), errors against Embree, and in the debug-counter mode the
//! node loads, triangle tests and bytes per ray; optionally over several workgroup
//! shapes (the traversal experiment).
//!
//! ```text
//! cargo run --release -p bench --example cwbvh_time -- [--size 1920x1080] [--reps 20]
//!     [--scenes dragon,sphere:100000,sphere:1000000,sphere:10000000]
//!     [--methods gpu-cast:bvh,gpu-cast:cwbvh] [--wg 8x8,8x4,16x8,16x16]
//!     [--order row,morton] [--no-validate] [--out FILE.json]
//! ```
//! `sphere:N` here takes any N (the built-in generator, without the CLI's 2*10^6 cap).
//! Morton order (`PixelOrder::Morton`) runs only on square power-of-two workgroups.
//! Each row: one method at one workgroup shape and pixel order, timed after the counting run (which is
//! a separate renderer: the timed kernel has the counters compiled out).

mod common;

use anyhow::{bail, Context, Result};
use render::gpu::cast::{CastOptions, GpuCastRenderer, PixelOrder};
use render::{camera_for, compare, load_scene, Method, Renderer, Scene, View};

use common::median;

fn scene_of(spec: &str) -> Result<Scene> {
    if let Some(n) = spec.strip_prefix("sphere:") {
        let n: usize = n.parse().with_context(|| format!("scene {spec}"))?;
        return Ok(render::builtin::sphere(n));
    }
    Ok(load_scene(spec, None)?)
}

fn main() -> Result<()> {
    // SAFETY: first in `main`, before any other thread
    unsafe { common::allocator::keep_freed_memory() };
    let args = common::Args::from_env();
    let arg = |name: &str| args.value(name);
    let (w, h) = args.size("1920x1080")?;
    let reps: usize = args.parsed("--reps", 20)?;
    let scenes = arg("--scenes")
        .unwrap_or_else(|| "dragon,sphere:100000,sphere:1000000,sphere:10000000".into());
    let methods = arg("--methods").unwrap_or_else(|| "gpu-cast:bvh,gpu-cast:cwbvh".into());
    let wgs: Vec<(u32, u32)> = arg("--wg")
        .unwrap_or_else(|| "8x8".into())
        .split(',')
        .map(|s| {
            let (a, b) = s.split_once('x').context("--wg WxH,...")?;
            Ok((a.parse()?, b.parse()?))
        })
        .collect::<Result<_>>()?;
    let orders: Vec<PixelOrder> = arg("--order")
        .unwrap_or_else(|| "row".into())
        .split(',')
        .map(|s| match s {
            "row" => Ok(PixelOrder::RowMajor),
            "morton" => Ok(PixelOrder::Morton),
            _ => bail!("--order: row or morton, not {s}"),
        })
        .collect::<Result<_>>()?;
    let validate = !args.flag("--no-validate");
    let out = arg("--out");

    let ctx = render::gpu::GpuContext::shared()?;
    eprintln!(
        "adapter: {}; {w}x{h}, median of {reps} timed frames",
        ctx.describe()
    );
    println!(
        "{:<16} {:>9} {:<22} {:>6} {:>9} {:>9} {:>10} {:>8} {:>8} {:>8} {:>9} {:>6} {:>6}",
        "scene",
        "tris",
        "method",
        "wg",
        "build ms",
        "MB",
        "render ms",
        "Grays/s",
        "nodes/r",
        "tris/r",
        "bytes/r",
        "errors",
        "cuts"
    );
    let mut rows = Vec::new();
    for spec in scenes.split(',') {
        let scene = scene_of(spec)?;
        let cam = camera_for(&scene, View::Base, w, h);
        let rays = (w as u64) * (h as u64);
        let reference = if validate {
            Some(Method::Embree.prepare(&scene)?.render(&cam)?)
        } else {
            None
        };
        let tris = scene.triangles();
        for m in methods.split(',') {
            let Method::GpuCast(kind, isect) = Method::parse(m)? else {
                bail!("{m} is not a gpu-cast method");
            };
            // counting run (debug mode: counters compiled in), once per method
            let mut counted = GpuCastRenderer::with_options(
                &tris,
                kind,
                CastOptions {
                    isect,
                    count_visits: true,
                    ..Default::default()
                },
            )?;
            let (hb, stopped) = counted.render_raw(&cam)?;
            let v = counted.last_visits().context("counting mode")?;
            let errors = reference.as_ref().map(|r| compare(&hb, r).errors);
            let info = counted.build_info();
            drop(counted);
            for (&wg, &order) in wgs.iter().flat_map(|w| orders.iter().map(move |o| (w, o))) {
                if order == PixelOrder::Morton && (wg.0 != wg.1 || !wg.0.is_power_of_two()) {
                    continue;
                }
                let mut r = GpuCastRenderer::with_options(
                    &tris,
                    kind,
                    CastOptions {
                        isect,
                        workgroup: wg,
                        pixel_order: order,
                        ..Default::default()
                    },
                )?;
                let t = r.time(&cam, 3, reps)?;
                let ms = median(&t.render_ms);
                let row = serde_json::json!({
                    "scene": scene.name, "triangles": scene.triangle_count(), "method": m,
                    "workgroup": [wg.0, wg.1], "pixel_order": format!("{order:?}"), "width": w, "height": h,
                    "build_ms": info.build_ms, "structure_bytes": info.structure_bytes,
                    "render_ms_median": ms, "render_ms": t.render_ms, "clock": format!("{:?}", t.clock),
                    "gpu_clock_mhz": t.gpu_clock_mhz, "discarded_samples": t.discarded_samples,
                    "node_loads_per_ray": v.node_loads as f64 / rays as f64,
                    "tri_tests_per_ray": v.tri_tests as f64 / rays as f64,
                    "bytes_per_ray": v.bytes_per_ray(rays), "node_record_bytes": v.node_bytes,
                    "errors_vs_embree": errors, "stopped_pixels": stopped,
                    "adapter": ctx.describe(),
                });
                println!(
                    "{:<16} {:>9} {:<22} {:>6} {:>9.1} {:>9.2} {:>10.4} {:>8.2} {:>8.1} {:>8.2} {:>9.0} {:>6} {:>6}",
                    scene.name,
                    scene.triangle_count(),
                    m,
                    format!(
                        "{}x{}{}",
                        wg.0,
                        wg.1,
                        if order == PixelOrder::Morton { "m" } else { "" }
                    ),
                    info.build_ms,
                    info.structure_bytes as f64 / 1e6,
                    ms,
                    rays as f64 / (ms * 1e-3) / 1e9,
                    v.node_loads as f64 / rays as f64,
                    v.tri_tests as f64 / rays as f64,
                    v.bytes_per_ray(rays),
                    errors.map_or("-".into(), |e| e.to_string()),
                    stopped
                );
                rows.push(row);
            }
        }
    }
    if let Some(p) = out {
        std::fs::write(&p, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("cannot write {p}"))?;
    }
    Ok(())
}

//! The kd-tree's SAH cost of a triangle test (`KdTreeParams::intersect_cost`, node
//! visits cost 1) on the GPU: per scene and cost, the tree's build time, nodes and
//! references, and `gpu-cast:kdtree`'s GPU time per frame of primary rays (timestamps
//! through `Renderer::time`, median), its hits checked against Embree's.
//!
//! ```text
//! cargo run --release -p bench --example kd_cost_time -- [--size 1920x1080] [--reps 20]
//!     [--scenes dragon,elephant,sphere:1000000] [--costs 1.5,0.7,0.5,0.3]
//!     [--small-nodes 64] [--out FILE.json]
//! ```
//! With several `--small-nodes` values (`KdTreeParams::small_nodes`; 0 builds the exact
//! tree below the binned top levels, `KdTreeParams::binned_above`, left at its default),
//! every cost is built and timed with each, in turn.

mod common;

use accel::kdtree::{KdTree, KdTreeParams};
use accel::structure::StructureKind;
use anyhow::{Context, Result};
use render::gpu::buffers::{storage_init, upload_triangles};
use render::gpu::cast::{CastOptions, GpuCastRenderer, Parts};
use render::{camera_for, compare, load_scene, Method, Renderer, View};

use common::median;

fn main() -> Result<()> {
    // SAFETY: first in `main`, before any other thread
    unsafe { common::allocator::keep_freed_memory() };
    let args = common::Args::from_env();
    let (w, h) = args.size("1920x1080")?;
    let reps: usize = args.parsed("--reps", 20)?;
    let scenes = args
        .value("--scenes")
        .unwrap_or_else(|| "dragon,elephant,sphere:1000000".into());
    let costs: Vec<f32> = args.list("--costs", "1.5,0.7,0.5,0.3")?;
    let smalls: Vec<usize> = args.list(
        "--small-nodes",
        &KdTreeParams::default().small_nodes.to_string(),
    )?;
    let ctx = render::gpu::GpuContext::shared()?;
    eprintln!(
        "adapter: {}; {w}x{h}, median of {reps} timed frames",
        ctx.describe()
    );
    println!(
        "{:<16} {:>6} {:>6} {:>9} {:>9} {:>9} {:>10} {:>10} {:>6}",
        "scene", "cost", "small", "build ms", "nodes", "refs", "render ms", "spread", "errors"
    );
    let mut rows = Vec::new();
    for spec in scenes.split(',') {
        let scene = load_scene(spec, None)?;
        let cam = camera_for(&scene, View::Base, w, h);
        let reference = Method::Embree.prepare(&scene)?.render(&cam)?;
        let tris = scene.triangles();
        let tris_buf = upload_triangles(ctx, "triangles", &tris)?;
        let upload = |label: &str, bytes: &[u8]| {
            storage_init(ctx, label, bytes, wgpu::BufferUsages::empty())
        };
        let trees = costs
            .iter()
            .flat_map(|&c| smalls.iter().map(move |&s| (c, s)));
        for (cost, small) in trees {
            let prm = KdTreeParams {
                intersect_cost: cost,
                small_nodes: small,
                ..Default::default()
            };
            let kd = KdTree::build_with(&tris, &prm);
            let tree = kd.tree();
            let stats = accel::Accel::stats(&kd).clone();
            let parts = Parts {
                kind: StructureKind::KdTree,
                label: format!("kdtree@{cost}/{small}"),
                tris: tris_buf.clone(),
                nodes: upload("nodes", bytemuck::cast_slice(&tree.nodes))?,
                prims: upload("prims", bytemuck::cast_slice(&tree.prims))?,
                n_tris: tris.len() as u32,
                n_nodes: tree.nodes.len() as u32,
                tree_depth: kd.max_depth(),
                build_ms: stats.build_ms,
                upload_ms: 0.0,
                stats: stats.clone(),
                build_notes: format!("kdtree with intersect_cost {cost}, small_nodes {small}"),
            };
            let mut r = GpuCastRenderer::from_parts(parts, CastOptions::default())?;
            let errors = compare(&r.render(&cam)?, &reference).errors;
            let t = r.time(&cam, 3, reps)?;
            let ms = median(&t.render_ms);
            let lo = t.render_ms.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = t.render_ms.iter().copied().fold(0.0, f64::max);
            println!(
                "{:<16} {:>6} {:>6} {:>9.1} {:>9} {:>9} {:>10.4} {:>10} {:>6}",
                scene.name,
                cost,
                small,
                stats.build_ms,
                tree.nodes.len(),
                tree.prims.len(),
                ms,
                format!("{lo:.3}-{hi:.3}"),
                errors
            );
            rows.push(serde_json::json!({
                "scene": scene.name, "triangles": scene.triangle_count(), "intersect_cost": cost,
                "small_nodes": small,
                "build_ms": stats.build_ms, "nodes": tree.nodes.len(), "refs": tree.prims.len(),
                "depth": kd.max_depth(), "width": w, "height": h,
                "render_ms_median": ms, "render_ms": t.render_ms, "clock": format!("{:?}", t.clock),
                "gpu_clock_mhz": t.gpu_clock_mhz, "discarded_samples": t.discarded_samples,
                "errors_vs_embree": errors, "adapter": ctx.describe(),
            }));
        }
    }
    if let Some(p) = args.value("--out") {
        std::fs::write(&p, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("cannot write {p}"))?;
    }
    Ok(())
}

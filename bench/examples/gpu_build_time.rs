//! The GPU LBVH builder (`render::gpu::build`) against the CPU `bvh` with the fast
//! preset (`BvhParams::fast()`) and with the default one (`quality`, the tree that
//! `gpu-cast:bvh` traces): build time and Mtris/s, and the same `gpu-cast:bvh` kernel
//! timed over every tree.
//!
//! ```text
//! cargo run --release -p bench --example gpu_build_time -- [--scenes dragon,sphere:1000000]
//!     [--sizes 100000,1000000,10000000] [--quality-max 2000000] [--reps 10]
//!     [--size 1920x1080] [--trace-reps 10] [--orders dfs,prefix] [--no-check]
//!     [--out FILE.json]
//! ```
//! `--scenes` takes any scene spec (`sphere:N` for any N); `--sizes N,...` is short for
//! `sphere:N,...` and is added after them (default: the three spheres when `--scenes` is
//! not given). Per scene: the GPU build once to warm up, then the median of `--reps`
//! builds (GPU timestamps where the adapter has trusted ones, else the wall clock around
//! submit and wait); the CPU builds, median of up to 3 (the quality tree only up to
//! `--quality-max` triangles: it takes seconds at 10^7); with `--check` (the default) the
//! GPU tree against its CPU twin (`accel::lbvh`) node for node, and every image against
//! the fast tree's; the kernel's time per frame over each tree (median of
//! `--trace-reps`, base view), its ratio to both CPU trees, and, from a counting run,
//! node loads and triangle tests per ray.

mod common;

use accel::bvh::{Bvh, BvhParams, BvhPreset};
use accel::{Accel, StructureKind};
use anyhow::{Context, Result};
use render::gpu::build::{upload_tree, upload_triangles, GpuLbvh, Order};
use render::gpu::cast::{CastOptions, GpuCastRenderer, Parts};
use render::{camera_for, compare, load_scene, Renderer, View};
use std::time::Instant;

use common::median;

/// A CPU-built `bvh` with the given preset: the median build time of up to 3, the tree
/// uploaded, as a tree to trace.
fn cpu_tree(
    tris: &accel::Triangles,
    tris_buf: &wgpu::Buffer,
    upload_ms: f64,
    reps: usize,
    preset: BvhPreset,
) -> Result<Tree> {
    let params = BvhParams::preset(preset);
    let preset = preset.name();
    let mut ms = Vec::new();
    let mut built = None;
    for _ in 0..reps.clamp(1, 3) {
        let t0 = Instant::now();
        let b = Bvh::build_with(tris, &params);
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
        built = Some(b);
    }
    let b = built.expect("at least one build");
    let st = b.stats().clone();
    let (nodes, prims) = upload_tree(b.tree())?;
    Ok(Tree {
        name: format!("bvh:{preset} (CPU)"),
        parts: Parts {
            kind: StructureKind::Bvh,
            label: format!("bvh:{preset}"),
            tris: tris_buf.clone(),
            nodes,
            prims,
            n_tris: tris.len() as u32,
            n_nodes: b.tree().nodes.len() as u32,
            tree_depth: st.max_leaf_depth,
            build_ms: median(&ms),
            upload_ms,
            stats: st,
            build_notes: format!("bvh, {preset} preset (CPU)"),
        },
        build_all: ms.clone(),
        wall_all: ms,
        clock: "cpu-wall",
        check: String::new(),
        _builder: None,
    })
}

/// A cast renderer over a tree already in GPU buffers.
fn caster(parts: &Parts, count: bool) -> Result<GpuCastRenderer> {
    GpuCastRenderer::from_parts(
        Parts {
            kind: parts.kind,
            label: parts.label.clone(),
            tris: parts.tris.clone(),
            nodes: parts.nodes.clone(),
            prims: parts.prims.clone(),
            n_tris: parts.n_tris,
            n_nodes: parts.n_nodes,
            tree_depth: parts.tree_depth,
            build_ms: parts.build_ms,
            upload_ms: parts.upload_ms,
            stats: parts.stats.clone(),
            build_notes: parts.build_notes.clone(),
        },
        CastOptions {
            count_visits: count,
            ..Default::default()
        },
    )
}

/// One tree to trace: its buffers and figures (and the builder that owns a GPU tree).
struct Tree {
    name: String,
    parts: Parts,
    build_all: Vec<f64>,
    wall_all: Vec<f64>,
    clock: &'static str,
    check: String,
    _builder: Option<GpuLbvh>,
}

fn main() -> Result<()> {
    // SAFETY: first in `main`, before any other thread
    unsafe { common::allocator::keep_freed_memory() };
    let args = common::Args::from_env();
    let arg = |name: &str| args.value(name);
    let mut scenes: Vec<String> = match arg("--scenes") {
        Some(list) => list.split(',').map(String::from).collect(),
        None => Vec::new(),
    };
    let sizes = arg("--sizes").or_else(|| {
        scenes
            .is_empty()
            .then(|| "100000,1000000,10000000".to_string())
    });
    for n in sizes.iter().flat_map(|s| s.split(',')) {
        let n: usize = n.parse().with_context(|| format!("--sizes: {n}"))?;
        scenes.push(format!("sphere:{n}"));
    }
    let quality_max: usize = args.parsed("--quality-max", 2_000_000)?;
    let reps: usize = args.parsed("--reps", 10)?;
    let trace_reps: usize = args.parsed("--trace-reps", 10)?;
    let (w, h) = args.size("1920x1080")?;
    let check = !args.flag("--no-check");
    let orders: Vec<Order> = arg("--orders")
        .unwrap_or_else(|| "dfs,prefix".into())
        .split(',')
        .map(|o| {
            Order::ALL
                .into_iter()
                .find(|x| x.name() == o)
                .with_context(|| format!("--orders: dfs or prefix, not {o}"))
        })
        .collect::<Result<_>>()?;
    let out = arg("--out");
    let ctx = render::gpu::GpuContext::shared()?;
    eprintln!(
        "adapter: {}; max_storage_buffer_binding_size {} MiB; {w}x{h}",
        ctx.describe(),
        ctx.limits.max_storage_buffer_binding_size / 1048576
    );
    println!(
        "{:<16} {:>9} {:<18} {:>10} {:>9} {:>8} {:>6} {:>8} {:>10} {:>7} {:>7} {:>8} {:>8}  check",
        "scene",
        "tris",
        "tree",
        "build ms",
        "Mtris/s",
        "SAH",
        "depth",
        "MB",
        "trace ms",
        "x fast",
        "x qual",
        "nodes/r",
        "tris/r"
    );
    let mut rows = Vec::new();
    for spec in &scenes {
        let scene = load_scene(spec, None)?;
        let tris = scene.triangles();
        let nt = tris.len();
        let cam = camera_for(&scene, View::Base, w, h);
        let rays = w as f64 * h as f64;

        // the CPU trees in GPU buffers: fast first (every image is compared with its)
        let t0 = Instant::now();
        let tris_buf = upload_triangles(&tris)?;
        let upload_ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut trees = vec![cpu_tree(
            &tris,
            &tris_buf,
            upload_ms,
            reps,
            BvhPreset::Fast,
        )?];
        if nt <= quality_max {
            trees.push(cpu_tree(
                &tris,
                &tris_buf,
                upload_ms,
                reps,
                BvhPreset::Quality,
            )?);
        }
        // the GPU trees
        for &order in &orders {
            let g = GpuLbvh::new_with(&tris_buf, nt as u32, order)?;
            let first = g.build()?;
            let mut gpu_ms = Vec::new();
            let mut wall_ms = Vec::new();
            let mut clock = first.clock();
            for _ in 0..reps {
                let t = g.build()?;
                gpu_ms.push(t.ms());
                wall_ms.push(t.wall_ms);
                clock = t.clock();
            }
            let gpu_build = median(&gpu_ms);
            let gtree = g.download()?;
            let gstats = accel::BuildStats::from_tree(&gtree, gpu_build);
            let depth = g.depth()?;
            let check_msg = if check {
                let twin = accel::lbvh::build_with(&tris, order);
                let bad = gtree
                    .nodes
                    .iter()
                    .zip(&twin.tree.nodes)
                    .filter(|(a, b)| !accel::lbvh::same_bits(a, b))
                    .count()
                    + gtree.nodes.len().abs_diff(twin.tree.nodes.len());
                let prims_ok = gtree.prims == twin.ids;
                let valid = gtree
                    .validate(nt, |i| tris.bounds_of(i), accel::bvh::PROMISES)
                    .err();
                format!(
                    "twin: {bad} nodes differ, prims {}, validate {}",
                    if prims_ok { "same" } else { "DIFFER" },
                    valid.unwrap_or_else(|| "ok".into())
                )
            } else {
                "not checked".into()
            };
            drop(gtree);
            trees.push(Tree {
                name: format!("lbvh:{} (GPU)", order.name()),
                parts: Parts {
                    kind: StructureKind::Bvh,
                    label: "bvh-gpubuild".into(),
                    tris: tris_buf.clone(),
                    nodes: g.nodes().clone(),
                    prims: g.prims().clone(),
                    n_tris: nt as u32,
                    n_nodes: g.n_nodes(),
                    tree_depth: depth,
                    build_ms: gpu_build,
                    upload_ms,
                    stats: gstats,
                    build_notes: "LBVH on the GPU".into(),
                },
                build_all: gpu_ms,
                wall_all: wall_ms,
                clock,
                check: check_msg,
                _builder: Some(g),
            });
        }

        // the same kernel over every tree
        let mut base: Option<(f64, render::HitBuffer)> = None;
        let mut quality_ms: Option<f64> = None;
        for t in &trees {
            let mut counted = caster(&t.parts, true)?;
            let img = counted.render(&cam)?;
            let v = counted.last_visits().context("counting mode")?;
            drop(counted);
            let mut r = caster(&t.parts, false)?;
            let tt = r.time(&cam, 2, trace_reps)?;
            drop(r);
            let tms = median(&tt.render_ms);
            let (base_ms, diff) = match &base {
                None => (tms, None),
                Some((ms, im)) => (*ms, Some(compare(&img, im))),
            };
            if t.parts.label == "bvh:quality" {
                quality_ms = Some(tms);
            }
            let vs_quality = quality_ms.map(|q| tms / q);
            let st = &t.parts.stats;
            let build_ms = t.parts.build_ms;
            let line_check = match diff {
                Some(d) => {
                    let img = format!("image vs bvh:fast: {} errors, {} ties", d.errors, d.ties());
                    if t.check.is_empty() {
                        img
                    } else {
                        format!("{}; {img}", t.check)
                    }
                }
                None => String::new(),
            };
            println!(
                "{:<16} {:>9} {:<18} {:>10.3} {:>9.1} {:>8.2} {:>6} {:>8.1} {:>10.4} {:>7.3} {:>7} {:>8.1} {:>8.2}  {}",
                scene.name,
                nt,
                t.name,
                build_ms,
                nt as f64 / build_ms / 1e3,
                st.sah_cost,
                st.max_leaf_depth,
                st.bytes as f64 / 1e6,
                tms,
                tms / base_ms,
                vs_quality.map_or("-".into(), |r| format!("{r:.3}")),
                v.node_loads as f64 / rays,
                v.tri_tests as f64 / rays,
                line_check
            );
            rows.push(serde_json::json!({
                "scene": scene.name, "triangles": nt, "tree": t.name, "build_ms": build_ms,
                "build_ms_all": t.build_all, "build_wall_ms_all": t.wall_all,
                "build_clock": t.clock,
                "mtris_per_s": nt as f64 / build_ms / 1e3,
                "sah": st.sah_cost, "depth": st.max_leaf_depth, "nodes": st.nodes, "bytes": st.bytes,
                "trace_ms_median": tms, "trace_ms_all": tt.render_ms, "trace_clock": format!("{:?}", tt.clock),
                "gpu_clock_mhz": tt.gpu_clock_mhz, "trace_vs_cpu_bvh": tms / base_ms,
                "trace_vs_cpu_bvh_quality": vs_quality,
                "node_loads_per_ray": v.node_loads as f64 / rays, "tri_tests_per_ray": v.tri_tests as f64 / rays,
                "bytes_per_ray": v.bytes_per_ray(rays as u64),
                "width": w, "height": h, "check": line_check,
                "adapter": ctx.describe(),
            }));
            if base.is_none() {
                base = Some((tms, img));
            }
        }
    }
    if let Some(p) = out {
        std::fs::write(&p, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("cannot write {p}"))?;
    }
    Ok(())
}

//! CPU traversal (one thread, or `--threads N` sharing each chunk) against Embree's `rtcIntersect1` on the same rays, timed in
//! interleaved chunks: every method traces chunk k before any traces chunk k+1, so a
//! load change on a shared machine hits every method alike and the ratios hold where
//! absolute figures drift (the 2-core dev machine runs builds beside it).
//!
//!   cargo run --release -p bench --example cpu_trace_ab -- [--scenes dragon,elephant]
//!     [--size 1920x1080] [--workloads primary,diffuse] [--kinds bvh8,bvh4]
//!     [--chunk 4096] [--passes 3] [--threads 1] [--order tiles|rows]
//!
//! `--order tiles` (the default) hands every method the rays of one pixel per ray in 8x8
//! tile order (row-major within a tile), the order `cpu-cast` renders packet structures
//! in; `rows` keeps the workload's row order. Structures that trace packets
//! (`bvh8-packet`) get 64 consecutive rays a call.
//!
//! Any-hit workloads (`shadow`, `ao`) trace `rtcOccluded1` and the structures' any-hit
//! traversal. `embree-robust-packet8` is Embree's packet API (`rtcIntersect8`) on the same rays, 8
//! consecutive rays a call (8 pixels of a row for primary rays; the same hits as
//! `rtcIntersect1`, tested in `render::embree`). `ACCEL_NO_AVX=1` times the wide BVHs' portable (SSE2) box test on the same machine.
//! Each method's figure is the sum over chunks of its per-chunk median over the passes.

mod common;

use accel::intersect::Isect;
use accel::registry::build;
use accel::structure::StructureKind;
use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use render::workload::{self, Workload};
use render::{camera_for, View};

fn main() -> Result<()> {
    // SAFETY: first in `main`, before any other thread
    unsafe { common::allocator::keep_freed_memory() };
    let args = common::Args::from_env();
    let arg = |name: &str| args.value(name);
    let scenes = arg("--scenes").unwrap_or_else(|| "dragon,elephant".into());
    let (w, h) = args.size("1920x1080")?;
    let workloads: Vec<Workload> = args.workloads("primary,diffuse")?;
    let kinds: Vec<StructureKind> = arg("--kinds")
        .unwrap_or_else(|| "bvh8,bvh4".into())
        .split(',')
        .map(|k| {
            StructureKind::ALL
                .into_iter()
                .find(|s| s.name() == k)
                .with_context(|| format!("--kinds: no structure {k}"))
        })
        .collect::<Result<_>>()?;
    let chunk: usize = args.parsed("--chunk", 4096)?;
    let passes: usize = args.parsed("--passes", 3)?;
    let threads: usize = args.parsed("--threads", 1)?;
    let tiles = match arg("--order").as_deref() {
        None | Some("tiles") => true,
        Some("rows") => false,
        Some(o) => bail!("--order: {o} is neither tiles nor rows"),
    };
    if chunk == 0 || passes == 0 || threads == 0 {
        bail!("--chunk, --passes and --threads must be positive");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    println!(
        "{threads} thread(s), {w}x{h}, chunks of {chunk} rays, median of {passes} passes per chunk"
    );
    println!(
        "{:<10} {:<8} {:<24} {:>9} {:>8} {:>7}",
        "scene", "rays", "method", "Mrays/s", "vs embree", "hits"
    );
    for name in scenes.split(',') {
        let scene = render::load_scene(name, None)?;
        let tris = scene.triangles();
        let cam = camera_for(&scene, View::Base, w, h);
        let embree = render::embree::EmbreeScene::new(&scene, true)?;
        let structures: Vec<_> = kinds.iter().map(|&k| build(k, &tris)).collect();
        for &wl in &workloads {
            let rays = workload::generate(&scene, &cam, wl, common::TRACE_SEED)?;
            let q = rays.query;
            let any = q == accel::intersect::Query::Any;
            let mut rays: Vec<accel::Ray> = rays.rays.rays.iter().map(|r| r.ray()).collect();
            if tiles && rays.len() == (w * h) as usize {
                rays = tile_order(w, h).map(|i| rays[i]).collect();
            }
            // method 0: Embree rtcIntersect1; 1: Embree rtcIntersect8 over 8 consecutive
            // rays (8 pixels of a row, for primary rays); then each structure with
            // Möller–Trumbore
            const SINGLE_REFS: usize = 2;
            let n_methods = SINGLE_REFS + structures.len();
            let mut hits = vec![0usize; n_methods];
            // Embree's packet binding is closest-hit only: no packet row for any-hit rays
            let methods: Vec<usize> = (0..n_methods).filter(|&m| !(any && m == 1)).collect();
            let trace_with = |m: usize, rays: &[accel::Ray]| -> usize {
                if m == 1 {
                    let mut out = [accel::Hit::NONE; 8];
                    return rays
                        .chunks(8)
                        .map(|c| {
                            embree.intersect8(c, &mut out);
                            out[..c.len()].iter().filter(|h| h.is_hit()).count()
                        })
                        .sum();
                }
                if m >= SINGLE_REFS && structures[m - SINGLE_REFS].packet_rays() > 1 {
                    let s = &structures[m - SINGLE_REFS];
                    let mut out = vec![accel::Hit::NONE; rays.len()];
                    s.trace_many(&tris, rays, Isect::MollerTrumbore, q, &mut out);
                    return out.iter().filter(|h| h.is_hit()).count();
                }
                rays.iter()
                    .map(|r| {
                        if m == 0 {
                            return if any {
                                embree.occluded(r) as usize
                            } else {
                                embree.intersect(r).is_hit() as usize
                            };
                        }
                        let s = &structures[m - SINGLE_REFS];
                        s.trace(&tris, r, Isect::MollerTrumbore, q).is_hit() as usize
                    })
                    .sum()
            };
            let secs = common::interleaved_chunks(
                &rays,
                chunk,
                passes,
                &methods,
                |m, c| {
                    if threads == 1 {
                        trace_with(m, c)
                    } else {
                        pool.install(|| c.par_chunks(64).map(|p| trace_with(m, p)).sum())
                    }
                },
                |m, h| hits[m] += h,
            );
            for &m in &methods {
                let label = match m {
                    0 => "embree-robust".to_string(),
                    1 => "embree-robust-packet8".to_string(),
                    _ => kinds[m - SINGLE_REFS].name().to_string(),
                };
                let mrays = rays.len() as f64 / secs[m] / 1e6;
                println!(
                    "{:<10} {:<8} {:<24} {:>9.2} {:>8.3} {:>7}",
                    name,
                    wl.name(),
                    label,
                    mrays,
                    secs[0] / secs[m],
                    hits[m]
                );
            }
        }
    }
    Ok(())
}

/// Pixel indices (`y * w + x`) in 8x8 tile order, row-major within each tile.
fn tile_order(w: u32, h: u32) -> impl Iterator<Item = usize> {
    (0..h.div_ceil(8)).flat_map(move |ty| {
        (0..w.div_ceil(8)).flat_map(move |tx| {
            (ty * 8..(ty * 8 + 8).min(h))
                .flat_map(move |y| (tx * 8..(tx * 8 + 8).min(w)).map(move |x| (y * w + x) as usize))
        })
    })
}

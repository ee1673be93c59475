//! The kd-tree's build time and a hash of the tree it builds, for timing a change to
//! the builder that must not change the tree (NOTES.md v25-v27).
//!
//! ```text
//! cargo run --release -p bench --example kd_build_time -- [--scenes sphere:1000000,dragon]
//!     [--reps 3] [--cost 0.5] [--empty-bonus 0.9] [--tasks-above 4096] [--chunks-above max,131072]
//!     [--chunk-len 32768] [--small-nodes 0,64] [--binned-above max,32768] [--sampled-from 65536]
//!     [--trace 960x540]
//!     [--workloads primary,diffuse,shadow] [--passes 3]
//! ```
//! Per scene and build: the wall time of `KdTree::build_parallel` (`RAYON_NUM_THREADS`
//! sets the threads), nodes, references, depth and a 64-bit hash of the node and
//! reference arrays' bytes (equal hashes: the same tree, bit for bit), and the process's
//! CPU time over the build (user plus system, in ms, and the system part) and its minor
//! page faults in thousands (from `/proc/self/stat`, 10 ms ticks: CPU time near threads
//! times wall time means busy threads, far below it idle ones), and the build's stages
//! (`BuildStats::stages`: root events, splits, assembly), then the subtrees it built
//! serially (`KdTree::serial_pieces`: how many, the sum of their times and the largest,
//! in ms: at many threads the largest is the build's tail). A setting's last tree is
//! freed before its next build, as `bench build` frees its warm-up build's, so the
//! first build of a process faults its memory in and the later ones reuse it. The parallel
//! settings are `KdParallel`'s (defaults as shown; `max` for never); with several
//! `--chunks-above` values the builds alternate between them, so their times come from
//! the same minutes. `--small-nodes` (a list too) sets `KdTreeParams::small_nodes`, which
//! changes the tree, and so do `--binned-above` (`KdTreeParams::binned_above`, a list,
//! `max` for never), `--sampled-from` (`KdTreeParams::sampled_from`, `max` for never),
//! `--empty-bonus` (`KdTreeParams::empty_bonus`) and `--cost`
//! (`KdTreeParams::intersect_cost`), lists too, which the tree's label shows where they
//! vary; every combination of the lists is built in turn. With `--trace`,
//! each scene's trees (one per tree setting, labelled small/binned) then trace the
//! workloads on one thread, in interleaved chunks of 4,096 rays (each tree traces a
//! chunk, median of `--passes`, before any traces the next), with Möller–Trumbore; the
//! rows give Mrays/s and the ratio to the first tree, and every tree's hits must be the
//! first one's, bit for bit (each is exact: the brute-force hits; for any-hit rays, whether they hit).

mod common;

use accel::intersect::{Hit, Isect};
use accel::kdtree::{KdParallel, KdTree, KdTreeParams};
use accel::structure::Accel;
use anyhow::{bail, Result};
use render::workload::{self, Workload};
use render::{camera_for, View};
use std::hash::{Hash, Hasher};
use std::time::Instant;

fn main() -> Result<()> {
    // SAFETY: first in `main`, before any other thread
    unsafe { common::allocator::keep_freed_memory() };
    let args = common::Args::from_env();
    let scenes = args
        .value("--scenes")
        .unwrap_or_else(|| "sphere:1000000,dragon".into());
    let reps: usize = args.parsed("--reps", 3)?;
    let trace = args
        .value("--trace")
        .map(|_| args.size_of("--trace", "960x540"))
        .transpose()?;
    let workloads: Vec<Workload> = args.workloads("primary,diffuse,shadow")?;
    let passes: usize = args.parsed("--passes", 3)?;
    if passes == 0 {
        bail!("--passes must be positive");
    }
    let base = KdTreeParams::default();
    let costs: Vec<f32> = args.list("--cost", &base.intersect_cost.to_string())?;
    let smalls: Vec<usize> = args.list("--small-nodes", &base.small_nodes.to_string())?;
    let count_of = |flag: &'static str| {
        move |s: &str| -> Result<usize> {
            if s == "max" {
                Ok(usize::MAX)
            } else {
                s.parse().map_err(|e| anyhow::anyhow!("{flag} {s:?}: {e}"))
            }
        }
    };
    let count = count_of("--chunks-above");
    let label = |n: usize| match n {
        usize::MAX => "max".to_string(),
        n => n.to_string(),
    };
    // a list of reference counts (`max` for never), the default's label if not given
    let counts = |flag: &'static str, default: usize| {
        args.value(flag)
            .unwrap_or_else(|| label(default))
            .split(',')
            .map(count_of(flag))
            .collect::<Result<Vec<usize>>>()
    };
    let binneds = counts("--binned-above", base.binned_above)?;
    let bonuses: Vec<f32> = args.list("--empty-bonus", &base.empty_bonus.to_string())?;
    let sampleds = counts("--sampled-from", base.sampled_from)?;
    // the settings that change the tree, each labelled small nodes/binned above, then the
    // bonus and the cost where they vary
    let mut trees: Vec<(String, KdTreeParams)> = Vec::new();
    for &small_nodes in &smalls {
        for &binned_above in &binneds {
            for &empty_bonus in &bonuses {
                for &intersect_cost in &costs {
                    for &sampled_from in &sampleds {
                        let mut l = format!("{small_nodes}/{}", label(binned_above));
                        if bonuses.len() > 1 {
                            l += &format!("/{empty_bonus}");
                        }
                        if costs.len() > 1 {
                            l += &format!("/c{intersect_cost}");
                        }
                        if sampleds.len() > 1 {
                            l += &format!("/s{}", label(sampled_from));
                        }
                        let p = KdTreeParams {
                            small_nodes,
                            binned_above,
                            empty_bonus,
                            intersect_cost,
                            sampled_from,
                            ..base.clone()
                        };
                        trees.push((l, p));
                    }
                }
            }
        }
    }
    let tree_labels: Vec<String> = trees.iter().map(|t| t.0.clone()).collect();
    let d = KdParallel::default();
    let tasks_above: usize = args.parsed("--tasks-above", d.tasks_above)?;
    let chunk_len: usize = args.parsed("--chunk-len", d.chunk_len)?;
    if chunk_len == 0 {
        anyhow::bail!("--chunk-len must be positive");
    }
    let pars = args
        .value("--chunks-above")
        .unwrap_or_else(|| d.chunks_above.to_string())
        .split(',')
        .map(|s| {
            Ok(KdParallel {
                tasks_above,
                chunks_above: count(s)?,
                chunk_len,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    println!(
        "{:<16} {:>13} {:>12} {:>10} {:>8} {:>7} {:>7} {:>9} {:>9} {:>6} {:>8}  tree hash         stages ms ({} thread(s))",
        "scene",
        "chunks above",
        "small/binned",
        "build ms",
        "cpu ms",
        "sys ms",
        "kfaults",
        "nodes",
        "refs",
        "depth",
        "SAH",
        rayon::current_num_threads()
    );
    for spec in scenes.split(',') {
        let scene = render::load_scene(spec, None)?;
        let tris = scene.triangles();
        let configs: Vec<_> = (0..trees.len())
            .flat_map(|i| pars.iter().map(move |p| (i, p)))
            .collect();
        // each setting's last tree, for `--trace` (the parallel settings build one tree)
        let mut last: Vec<Option<KdTree>> = trees.iter().map(|_| None).collect();
        for &(i, par) in (0..reps).flat_map(|_| &configs) {
            let params = &trees[i].1;
            // the setting's last tree freed first, as `bench build` frees its warm-up
            // build's: the allocator reuses its memory, no fresh pages to fault in
            drop(last[i].take());
            let p0 = common::ProcTimes::now();
            let t0 = Instant::now();
            let kd = KdTree::build_parallel(&tris, params, par);
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            let used = common::ProcTimes::now().zip(p0).map(|(b, a)| b.since(&a));
            let (cpu, sys, faults) = match used {
                Some(u) => (
                    format!("{:.0}", (u.user_s + u.sys_s) * 1e3),
                    format!("{:.0}", u.sys_s * 1e3),
                    format!("{:.1}", u.minor_faults as f64 / 1e3),
                ),
                None => ("-".into(), "-".into(), "-".into()),
            };
            let t = kd.tree();
            let mut h = std::collections::hash_map::DefaultHasher::new();
            bytemuck::cast_slice::<_, u8>(&t.nodes).hash(&mut h);
            t.prims.hash(&mut h);
            let above = label(par.chunks_above);
            println!(
                "{:<16} {:>13} {:>12} {:>10.1} {:>8} {:>7} {:>7} {:>9} {:>9} {:>6} {:>8.3}  {:016x}  {}; serial pieces {}, sum {:.1}, largest {:.1}",
                scene.name,
                above,
                tree_labels[i],
                ms,
                cpu,
                sys,
                faults,
                t.nodes.len(),
                t.prims.len(),
                kd.max_depth(),
                kd.stats().sah_cost,
                h.finish(),
                kd.stats()
                    .stages
                    .iter()
                    .map(|(name, ms)| format!("{name} {ms:.1}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                kd.serial_pieces().count,
                kd.serial_pieces().sum_ms,
                kd.serial_pieces().largest_ms,
            );
            last[i] = Some(kd);
        }
        if let Some(size) = &trace {
            let built: Vec<KdTree> = last
                .into_iter()
                .zip(&trees)
                .map(|(kd, t)| kd.unwrap_or_else(|| KdTree::build_with(&tris, &t.1)))
                .collect();
            trace_trees(
                &scene,
                &tris,
                &built,
                &tree_labels,
                *size,
                &workloads,
                passes,
            )?;
        }
    }
    Ok(())
}

/// Traces each workload through every tree (one thread, interleaved chunks) and prints
/// Mrays/s per tree; fails if a tree's hits are not the first tree's.
fn trace_trees(
    scene: &render::Scene,
    tris: &accel::Triangles,
    trees: &[KdTree],
    labels: &[String],
    (w, h): (u32, u32),
    workloads: &[Workload],
    passes: usize,
) -> Result<()> {
    let cam = camera_for(scene, View::Base, w, h);
    println!(
        "{:<16} {:<8} {:>12} {:>9} {:>9}",
        "scene", "rays", "small/binned", "Mrays/s", "vs first"
    );
    for &wl in workloads {
        let g = workload::generate(scene, &cam, wl, common::TRACE_SEED)?;
        let q = g.query;
        let rays: Vec<accel::Ray> = g.rays.rays.iter().map(|r| r.ray()).collect();
        let mut hits: Vec<Vec<Hit>> = vec![Vec::with_capacity(rays.len()); trees.len()];
        let ids: Vec<usize> = (0..trees.len()).collect();
        let secs = common::interleaved_chunks(
            &rays,
            4096,
            passes,
            &ids,
            |i, c| {
                c.iter()
                    .map(|r| trees[i].trace(tris, r, Isect::MollerTrumbore, q))
                    .collect::<Vec<Hit>>()
            },
            |i, out| hits[i].extend(out),
        );
        for (i, &t) in secs.iter().enumerate() {
            // any-hit rays may stop at another triangle: only whether they hit is fixed
            let any = q == accel::intersect::Query::Any;
            let same = |a: &Hit, b: &Hit| {
                a.is_hit() == b.is_hit()
                    && (any || (a.prim == b.prim && a.t.to_bits() == b.t.to_bits()))
            };
            if let Some(r) = (0..rays.len()).find(|&r| !same(&hits[i][r], &hits[0][r])) {
                bail!(
                    "{} {}: the tree {} (small nodes/binned above) hits ray {r} as {:?}, the first as {:?}",
                    scene.name,
                    wl.name(),
                    labels[i],
                    hits[i][r],
                    hits[0][r]
                );
            }
            println!(
                "{:<16} {:<8} {:>12} {:>9.3} {:>9.3}",
                scene.name,
                wl.name(),
                labels[i],
                rays.len() as f64 / t / 1e6,
                secs[0] / t,
            );
        }
    }
    Ok(())
}

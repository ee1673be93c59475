//! The kd-tree's build time and a hash of the tree it builds, for timing a change to
//! the builder that must not change the tree (NOTES.md v25-v27).
//!
//! ```text
//! cargo run --release -p bench --example kd_build_time -- [--scenes sphere:1000000,dragon]
//!     [--reps 3] [--cost 0.5] [--tasks-above 16384] [--chunks-above max,131072]
//!     [--chunk-len 32768]
//! ```
//! Per scene and build: the wall time of `KdTree::build_parallel` (`RAYON_NUM_THREADS`
//! sets the threads), nodes, references, depth and a 64-bit hash of the node and
//! reference arrays' bytes (equal hashes: the same tree, bit for bit). The parallel
//! settings are `KdParallel`'s (defaults as shown; `max` for never); with several
//! `--chunks-above` values the builds alternate between them, so their times come from
//! the same minutes.

mod common;

use accel::kdtree::{KdParallel, KdTree, KdTreeParams};
use anyhow::Result;
use std::hash::{Hash, Hasher};
use std::time::Instant;

fn main() -> Result<()> {
    let args = common::Args::from_env();
    let scenes = args
        .value("--scenes")
        .unwrap_or_else(|| "sphere:1000000,dragon".into());
    let reps: usize = args.parsed("--reps", 3)?;
    let params = KdTreeParams {
        intersect_cost: args.parsed("--cost", KdTreeParams::default().intersect_cost)?,
        ..Default::default()
    };
    let d = KdParallel::default();
    let count = |s: &str| -> Result<usize> {
        if s == "max" {
            Ok(usize::MAX)
        } else {
            s.parse()
                .map_err(|e| anyhow::anyhow!("--chunks-above {s:?}: {e}"))
        }
    };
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
        "{:<16} {:>13} {:>10} {:>9} {:>9} {:>6}  tree hash ({} thread(s))",
        "scene",
        "chunks above",
        "build ms",
        "nodes",
        "refs",
        "depth",
        rayon::current_num_threads()
    );
    for spec in scenes.split(',') {
        let scene = render::load_scene(spec, None)?;
        let tris = scene.triangles();
        for par in (0..reps).flat_map(|_| &pars) {
            let t0 = Instant::now();
            let kd = KdTree::build_parallel(&tris, &params, par);
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            let t = kd.tree();
            let mut h = std::collections::hash_map::DefaultHasher::new();
            bytemuck::cast_slice::<_, u8>(&t.nodes).hash(&mut h);
            t.prims.hash(&mut h);
            let above = match par.chunks_above {
                usize::MAX => "max".to_string(),
                n => n.to_string(),
            };
            println!(
                "{:<16} {:>13} {:>10.1} {:>9} {:>9} {:>6}  {:016x}",
                scene.name,
                above,
                ms,
                t.nodes.len(),
                t.prims.len(),
                kd.max_depth(),
                h.finish()
            );
        }
    }
    Ok(())
}

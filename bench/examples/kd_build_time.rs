//! The kd-tree's build time and a hash of the tree it builds, for timing a change to
//! the builder that must not change the tree (NOTES.md v25-v27).
//!
//! ```text
//! cargo run --release -p bench --example kd_build_time -- [--scenes sphere:1000000,dragon]
//!     [--reps 3] [--cost 0.5]
//! ```
//! Per scene and build: the wall time of `KdTree::build_with` (`RAYON_NUM_THREADS` sets
//! the threads), nodes, references, depth and a 64-bit hash of the node and reference
//! arrays' bytes (equal hashes: the same tree, bit for bit).

mod common;

use accel::kdtree::{KdTree, KdTreeParams};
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
    println!(
        "{:<16} {:>10} {:>9} {:>9} {:>6}  tree hash ({} thread(s))",
        "scene",
        "build ms",
        "nodes",
        "refs",
        "depth",
        rayon::current_num_threads()
    );
    for spec in scenes.split(',') {
        let scene = render::load_scene(spec, None)?;
        let tris = scene.triangles();
        for _ in 0..reps {
            let t0 = Instant::now();
            let kd = KdTree::build_with(&tris, &params);
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            let t = kd.tree();
            let mut h = std::collections::hash_map::DefaultHasher::new();
            bytemuck::cast_slice::<_, u8>(&t.nodes).hash(&mut h);
            t.prims.hash(&mut h);
            println!(
                "{:<16} {:>10.1} {:>9} {:>9} {:>6}  {:016x}",
                scene.name,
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

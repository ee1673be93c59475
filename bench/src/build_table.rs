//! `bench build`: every structure built for one scene, with its statistics.

use accel::structure::{build, StructureKind};
use anyhow::Result;
use std::time::Instant;

pub fn print(scene: &render::Scene, json: bool) -> Result<()> {
    let tris = scene.triangles();
    let mut rows = Vec::new();
    for kind in StructureKind::ALL {
        if kind == StructureKind::Brute {
            continue;
        }
        let t0 = Instant::now();
        let a = build(kind, &tris);
        let wall = t0.elapsed().as_secs_f64() * 1e3;
        let s = a.stats().clone();
        let valid = match a.flat() {
            Some(tree) => {
                let promises = accel::layout::Promises {
                    children_inside_parent: true,
                    leaf_box_bounds_triangles: false,
                };
                match tree.validate(tris.len(), |i| tris.bounds_of(i), promises) {
                    Ok(()) => "ok".to_string(),
                    Err(e) => format!("INVALID: {e}"),
                }
            }
            None => "n/a".into(),
        };
        rows.push((kind, s, wall, valid));
    }
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|(k, s, wall, valid)| {
                serde_json::json!({
                    "structure": k.name(), "build_ms": s.build_ms, "wall_ms": wall, "nodes": s.nodes, "leaves": s.leaves,
                    "max_leaf_depth": s.max_leaf_depth, "mean_leaf_depth": s.mean_leaf_depth,
                    "mean_prims_per_leaf": s.mean_prims_per_leaf, "references": s.references, "bytes": s.bytes,
                    "sah_cost": s.sah_cost, "validate": valid,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"scene": scene.name, "triangles": tris.len(), "structures": v})
            )?
        );
        return Ok(());
    }
    println!(
        "{:<12} {:>10} {:>9} {:>9} {:>6} {:>7} {:>8} {:>10} {:>10} {:>9}  validate",
        "structure",
        "build ms",
        "nodes",
        "leaves",
        "depth",
        "mean d",
        "prims/lf",
        "refs",
        "MiB",
        "SAH"
    );
    for (k, s, wall, valid) in &rows {
        let ms = if s.build_ms > 0.0 { s.build_ms } else { *wall };
        println!(
            "{:<12} {:>10.2} {:>9} {:>9} {:>6} {:>7.2} {:>8.2} {:>10} {:>10.2} {:>9.2}  {}",
            k.name(),
            ms,
            s.nodes,
            s.leaves,
            s.max_leaf_depth,
            s.mean_leaf_depth,
            s.mean_prims_per_leaf,
            s.references,
            s.bytes as f64 / 1048576.0,
            s.sah_cost,
            valid
        );
    }
    println!("(SAH cost relative to the root box, traversal 1, intersection 1; refs = primitive references in leaves)");
    Ok(())
}

//! `bench build`: Embree's build and every structure built for one scene, with its
//! statistics and its build rate against Embree's.

use accel::bvh::{Bvh, BvhParams, BvhPreset, DEFAULT_PRESET};
use accel::registry::build;
use accel::structure::{Accel, StructureKind};
use accel::BuildStats;
use anyhow::Result;
use std::time::Instant;

/// One row of the table. Embree reports no tree statistics: `stats` is `None` there.
struct Row {
    structure: String,
    build_ms: f64,
    stats: Option<BuildStats>,
    validate: String,
    /// One thread tracing one 320x180 frame of primary rays (base view): Mrays/s.
    trace_mrays: f64,
}

/// Primary rays of one 320x180 frame, base view (the criterion bench's rays).
fn frame_rays(scene: &render::Scene) -> Vec<accel::Ray> {
    let cam = render::camera_for(scene, render::View::Base, 320, 180);
    let rg = cam.raygen();
    (0..180)
        .flat_map(|y| (0..320).map(move |x| (x, y)))
        .map(|(x, y)| rg.ray(x, y))
        .collect()
}

/// Mrays/s of `hit` over `rays` on this thread, the best of three passes.
fn trace_rate(rays: &[accel::Ray], hit: impl Fn(&accel::Ray) -> bool) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t0 = Instant::now();
        let hits = rays.iter().filter(|r| hit(r)).count();
        std::hint::black_box(hits);
        best = best.min(t0.elapsed().as_secs_f64());
    }
    rays.len() as f64 / best / 1e6
}

fn validate(a: &dyn Accel, tris: &accel::Triangles) -> String {
    match a.flat() {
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
    }
}

fn structure_row(
    name: String,
    a: &dyn Accel,
    wall_ms: f64,
    tris: &accel::Triangles,
    rays: &[accel::Ray],
) -> Row {
    let s = a.stats().clone();
    Row {
        structure: name,
        build_ms: if s.build_ms > 0.0 {
            s.build_ms
        } else {
            wall_ms
        },
        validate: validate(a, tris),
        stats: Some(s),
        trace_mrays: trace_rate(rays, |r| a.intersect(tris, r).is_hit()),
    }
}

/// The GPU LBVH (`render::gpu::build`): its build time by the GPU's clock (timestamps,
/// or the wall clock around submit and wait on lavapipe), after one warm-up build where
/// `warm`; the tree read back for its statistics and the CPU trace rate
/// (`accel::lbvh::intersect`).
fn gpu_lbvh_row(tris: &accel::Triangles, rays: &[accel::Ray], warm: bool) -> Result<Row> {
    let buf = render::gpu::build::upload_triangles(tris)?;
    let b = render::gpu::build::GpuLbvh::new(&buf, tris.len() as u32)?;
    if warm {
        b.build()?;
    }
    let t = b.build()?;
    let tree = b.download()?;
    let mut stats = BuildStats::from_tree(&tree, t.ms());
    stats.stages = vec![("gpu lbvh", t.ms()), ("wall submit-wait", t.wall_ms)];
    let validate = match tree.validate(tris.len(), |i| tris.bounds_of(i), accel::bvh::PROMISES) {
        Ok(()) => "ok".to_string(),
        Err(e) => format!("INVALID: {e}"),
    };
    Ok(Row {
        structure: GPU_ROW.into(),
        build_ms: t.ms(),
        stats: Some(stats),
        validate,
        trace_mrays: trace_rate(rays, |r| accel::lbvh::intersect(&tree, tris, r).is_hit()),
    })
}

/// The row of the GPU-built LBVH.
const GPU_ROW: &str = "bvh-gpubuild";

/// One row after Embree's: a registered structure, a BVH preset that `bvh` does not
/// build, or the LBVH built on the GPU.
#[derive(Clone, Copy)]
enum Entry {
    Kind(StructureKind),
    Preset(BvhPreset),
    Gpu,
}

impl Entry {
    fn name(self) -> String {
        match self {
            Entry::Kind(k) => k.name().to_string(),
            Entry::Preset(p) => format!("bvh:{}", p.name()),
            Entry::Gpu => GPU_ROW.to_string(),
        }
    }
}

/// The table's rows after Embree's, in order: every structure but brute force, the
/// other BVH presets right after `bvh`, then the GPU LBVH.
fn entries() -> Vec<Entry> {
    let mut v = Vec::new();
    for kind in StructureKind::ALL {
        if kind == StructureKind::Brute {
            continue;
        }
        v.push(Entry::Kind(kind));
        if kind == StructureKind::Bvh {
            v.extend(
                BvhPreset::ALL
                    .into_iter()
                    .filter(|&p| p != DEFAULT_PRESET)
                    .map(Entry::Preset),
            );
        }
    }
    v.push(Entry::Gpu);
    v
}

/// Every row name `bench build --structures` accepts (Embree's row is always built).
pub fn structure_names() -> Vec<String> {
    entries().into_iter().map(Entry::name).collect()
}

/// Refuses a name of `only` that is not one of [`structure_names`].
pub fn check_names(only: &[String]) -> Result<()> {
    let names = structure_names();
    if let Some(bad) = only.iter().find(|o| !names.contains(o)) {
        anyhow::bail!(
            "unknown structure '{bad}' in --structures; known: {}",
            names.join(", ")
        );
    }
    Ok(())
}

/// Embree's row, then the rows of `only` (every structure when empty; each name must
/// be one of [`structure_names`]), as a table or as JSON. With `warm`, each row's build
/// is timed after one untimed build of the same structure: a process's first large
/// build faults its memory in (on the device's VM and the dev machine, about 2 ms a 2 MiB
/// page, 7% of a 10^7-triangle kd-tree build on 2 threads; NOTES.md v40), and the
/// allocator keeps it for the next, so without the warm-up a row's time depended on the
/// rows before it (the kd-tree, first, paid for the BVH after it).
pub fn print(scene: &render::Scene, json: bool, only: &[String], warm: bool) -> Result<()> {
    check_names(only)?;
    let tris = scene.triangles();
    let n = tris.len();
    let rays = frame_rays(scene);
    let mut rows = Vec::new();
    // Embree first: `rtcCommitScene` alone, with the reference renderer's flags.
    if warm {
        drop(render::embree::EmbreeScene::new(scene, true)?);
    }
    let embree = render::embree::EmbreeScene::new(scene, true)?;
    rows.push(Row {
        structure: "embree".into(),
        build_ms: embree.commit_ms,
        stats: None,
        validate: "n/a".into(),
        trace_mrays: trace_rate(&rays, |r| embree.intersect(r).is_hit()),
    });
    drop(embree);
    // a CPU row's structure (`None` for the GPU's, whose row builds its own)
    let cpu_build = |e: Entry| -> Option<Box<dyn Accel>> {
        match e {
            Entry::Kind(kind) => Some(build(kind, &tris)),
            Entry::Preset(p) => Some(Box::new(Bvh::build_with(&tris, &BvhParams::preset(p)))),
            Entry::Gpu => None,
        }
    };
    for e in entries() {
        let name = e.name();
        if !(only.is_empty() || only.contains(&name)) {
            continue;
        }
        if warm {
            drop(cpu_build(e));
        }
        let t0 = Instant::now();
        match cpu_build(e) {
            Some(a) => {
                let wall = t0.elapsed().as_secs_f64() * 1e3;
                rows.push(structure_row(name, a.as_ref(), wall, &tris, &rays));
            }
            // `gpu-cast:bvh-gpubuild`'s tree, where an adapter opens
            None => match gpu_lbvh_row(&tris, &rays, warm) {
                Ok(r) => rows.push(r),
                Err(e) => eprintln!("{GPU_ROW}: not run: {e:#}"),
            },
        }
    }
    let embree_ms = rows[0].build_ms;
    let mtris = |ms: f64| if ms > 0.0 { n as f64 / ms / 1e3 } else { 0.0 };
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| {
                let s = r.stats.as_ref();
                let stages: Vec<serde_json::Value> = s
                    .map(|s| {
                        s.stages
                            .iter()
                            .map(|(k, ms)| serde_json::json!({"stage": k, "ms": ms}))
                            .collect()
                    })
                    .unwrap_or_default();
                serde_json::json!({
                    "structure": r.structure,
                    "build_ms": r.build_ms,
                    "mtris_per_s": mtris(r.build_ms),
                    "rate_vs_embree": if r.build_ms > 0.0 { embree_ms / r.build_ms } else { 0.0 },
                    "nodes": s.map(|s| s.nodes),
                    "leaves": s.map(|s| s.leaves),
                    "refs": s.map(|s| s.references),
                    "bytes": s.map(|s| s.bytes),
                    "depth": s.map(|s| s.max_leaf_depth),
                    "mean_leaf_depth": s.map(|s| s.mean_leaf_depth),
                    "mean_prims_per_leaf": s.map(|s| s.mean_prims_per_leaf),
                    "sah": s.map(|s| s.sah_cost),
                    "stages": stages,
                    "trace_mrays_per_s": r.trace_mrays,
                    "validate": r.validate,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "scene": scene.name, "triangles": n, "threads": rayon::current_num_threads(),
                "warm_up_build": warm, "rows": v
            }))?
        );
        return Ok(());
    }
    println!(
        "{:<12} {:>10} {:>8} {:>7} {:>8} {:>9} {:>9} {:>6} {:>7} {:>8} {:>10} {:>10} {:>9}  validate",
        "structure",
        "build ms",
        "Mtris/s",
        "x embr",
        "trace",
        "nodes",
        "leaves",
        "depth",
        "mean d",
        "prims/lf",
        "refs",
        "MiB",
        "SAH"
    );
    for r in &rows {
        let ratio = if r.build_ms > 0.0 {
            embree_ms / r.build_ms
        } else {
            0.0
        };
        let head = format!(
            "{:<12} {:>10.2} {:>8.2} {:>7.3} {:>8.2}",
            r.structure,
            r.build_ms,
            mtris(r.build_ms),
            ratio,
            r.trace_mrays
        );
        match &r.stats {
            None => println!("{head}  (no tree statistics)"),
            Some(s) => println!(
                "{head} {:>9} {:>9} {:>6} {:>7.2} {:>8.2} {:>10} {:>10.2} {:>9.2}  {}",
                s.nodes,
                s.leaves,
                s.max_leaf_depth,
                s.mean_leaf_depth,
                s.mean_prims_per_leaf,
                s.references,
                s.bytes as f64 / 1048576.0,
                s.sah_cost,
                r.validate
            ),
        }
    }
    for r in &rows {
        if let Some(s) = r.stats.as_ref().filter(|s| !s.stages.is_empty()) {
            let st: Vec<String> = s
                .stages
                .iter()
                .map(|(k, ms)| format!("{k} {ms:.1}"))
                .collect();
            println!("  {} stages (ms): {}", r.structure, st.join(", "));
        }
    }
    println!(
        "(x embr = Embree's build time over this one, i.e. the build rate relative to Embree's; trace = Mrays/s of one thread over one 320x180 frame of \
         primary rays, base view, best of 3; embree = rtcCommitScene \
         with the reference's robust flag; bvh = the {} preset; bvh-gpubuild = the LBVH built on the GPU, timed by its clock; SAH cost relative to the root box, traversal 1, \
         intersection 1; refs = primitive references in leaves; {} threads; {})",
        DEFAULT_PRESET.name(),
        rayon::current_num_threads(),
        if warm {
            "each row's second build timed, after an untimed one"
        } else {
            "each row's first build timed (--cold)"
        }
    );
    Ok(())
}

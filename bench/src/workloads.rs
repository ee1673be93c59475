//! `bench workloads`: for one scene and view, every workload x method traced, validated
//! against the reference per ray, and timed (Mrays/s counted as rays traced, not as
//! pixels). [`measure`] is the function the report calls for its workload tables.

use anyhow::{bail, Result};
use render::ray_compare::RayComparison;
use render::workload::{Workload, WorkloadRays};
use render::{camera_for, load_scene, Method, Renderer, View};

#[derive(clap::Args, Clone)]
pub struct WorkloadArgs {
    /// Scene (as for render).
    #[arg(long, default_value = "cornell")]
    scene: String,
    /// Camera view: base or zoom50.
    #[arg(long, default_value = "base")]
    view: String,
    /// Image size WxH (the primary hits the secondary rays start from).
    #[arg(long, default_value = "1920x1080")]
    size: String,
    /// Comma-separated method names (rasterizers get the primary workload only).
    #[arg(
        long,
        default_value = "embree,cpu-cast:bvh,cpu-cast:kdtree,gpu-cast:bvh,gpu-cast:kdtree"
    )]
    methods: String,
    /// Comma-separated workloads: primary, shadow, ao, diffuse, random.
    #[arg(long, default_value = "primary,shadow,ao,diffuse,random")]
    workloads: String,
    /// Reference method of the validation.
    #[arg(long, default_value = "embree")]
    against: String,
    /// Seed of the ray generation.
    #[arg(long, default_value_t = render::workload::DEFAULT_SEED)]
    seed: u64,
    /// Timed runs per row (median reported).
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Untimed runs before them.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// One workload x method row.
#[derive(Clone, Debug, serde::Serialize)]
pub struct WorkloadRow {
    pub workload: String,
    pub method: String,
    /// Rays traced (for a rasterizer on `primary`: pixels).
    pub rays: usize,
    pub median_ms: f64,
    pub mrays_per_s: f64,
    pub timings: render::renderer::Timings,
    /// `None` for a rasterizer (primary: compare its image with `bench validate`).
    pub comparison: Option<RayComparison>,
    /// Why there is no figure (a method that serves primary rays only, an error).
    pub note: Option<String>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        0.0
    } else {
        s[s.len() / 2]
    }
}

fn row_of(
    w: &WorkloadRays,
    method: &Method,
    t: render::renderer::Timings,
    c: Option<RayComparison>,
    rays: usize,
) -> WorkloadRow {
    let ms = median(&t.render_ms);
    WorkloadRow {
        workload: w.workload.name().into(),
        method: method.name(),
        rays,
        median_ms: ms,
        mrays_per_s: if ms > 0.0 {
            rays as f64 / (ms * 1e3)
        } else {
            0.0
        },
        timings: t,
        comparison: c,
        note: None,
    }
}

/// Traces, validates and times every workload of `ws` with every method, methods in the
/// outer loop (each prepared once). Rasterizers time the camera view on `primary` and
/// get a note row elsewhere; a method that fails gets a note row with its error.
pub fn measure(
    scene: &render::Scene,
    cam: &render::Camera,
    ws: &[WorkloadRays],
    methods: &[Method],
    reference: &mut dyn Renderer,
    warmup: usize,
    reps: usize,
) -> Vec<WorkloadRow> {
    let mut rows = Vec::new();
    // The reference's answers, traced once per workload.
    let refs: Vec<Result<render::ray_compare::Reference, String>> = ws
        .iter()
        .map(|w| render::ray_compare::Reference::trace(reference, w).map_err(|e| format!("{e:#}")))
        .collect();
    for m in methods {
        let mut prepared = match m.prepare(scene) {
            Ok(r) => Some(r),
            Err(e) => {
                for w in ws {
                    rows.push(note_row(w, m, format!("cannot prepare: {e:#}")));
                }
                None
            }
        };
        let Some(r) = prepared.as_mut() else { continue };
        for (k, w) in ws.iter().enumerate() {
            let row = if m.serves_primary_only() {
                if w.workload == Workload::Primary {
                    r.time(cam, warmup, reps)
                        .map(|t| row_of(w, m, t, None, cam.width as usize * cam.height as usize))
                } else {
                    Ok(note_row(w, m, "serves primary rays only".into()))
                }
            } else {
                let reference = refs[k]
                    .as_ref()
                    .map_err(|e| anyhow::anyhow!("the reference failed: {e}"));
                reference
                    .and_then(|rf| render::ray_compare::validate_with(r.as_mut(), rf, w))
                    .and_then(|(c, _)| {
                        let t = r.time_trace(&w.rays, w.query, warmup, reps)?;
                        Ok(row_of(w, m, t, Some(c), w.len()))
                    })
            };
            rows.push(row.unwrap_or_else(|e| note_row(w, m, format!("{e:#}"))));
        }
    }
    rows
}

fn note_row(w: &WorkloadRays, m: &Method, note: String) -> WorkloadRow {
    WorkloadRow {
        workload: w.workload.name().into(),
        method: m.name(),
        rays: w.len(),
        median_ms: 0.0,
        mrays_per_s: 0.0,
        timings: render::renderer::Timings::cpu_wall(Vec::new()),
        comparison: None,
        note: Some(note),
    }
}

/// Every workload of `names` for the scene and camera, from one set of Embree primary hits.
pub fn generate_all(
    scene: &render::Scene,
    cam: &render::Camera,
    names: &[Workload],
    seed: u64,
) -> Result<Vec<WorkloadRays>> {
    let primary = if names.iter().any(|w| w.needs_primary_hits()) {
        render::embree::EmbreeScene::new(scene, true)?.render(cam)
    } else {
        render::HitBuffer::new(cam.width, cam.height)
    };
    names
        .iter()
        .map(|&w| render::workload::generate_from_hits(scene, cam, &primary, w, seed))
        .collect()
}

pub fn run(args: &WorkloadArgs, assets: Option<&std::path::Path>) -> Result<()> {
    let scene = load_scene(&args.scene, assets)?;
    let (w, h) = crate::args::parse_size(&args.size)?;
    let view = View::parse(&args.view)
        .ok_or_else(|| anyhow::anyhow!("--view '{}': expected base or zoom50", args.view))?;
    let cam = camera_for(&scene, view, w, h);
    let methods = args
        .methods
        .split(',')
        .map(|s| Method::parse(s.trim()))
        .collect::<Result<Vec<_>>>()?;
    let names = args
        .workloads
        .split(',')
        .map(|s| Workload::parse(s.trim()))
        .collect::<Result<Vec<_>>>()?;
    let against = Method::parse(&args.against)?;
    if against.serves_primary_only() {
        bail!(
            "--against {}: the reference must trace ray buffers (a ray caster or embree)",
            against.name()
        );
    }
    eprintln!("{}", scene.summary());
    let ws = generate_all(&scene, &cam, &names, args.seed)?;
    let mut reference = against.prepare(&scene)?;
    let rows = measure(
        &scene,
        &cam,
        &ws,
        &methods,
        reference.as_mut(),
        args.warmup,
        args.reps,
    );
    if args.json {
        let v = serde_json::json!({
            "scene": scene.name, "triangles": scene.triangle_count(), "view": view.name(),
            "width": w, "height": h, "seed": args.seed, "against": against.name(),
            "workloads": ws.iter().map(|w| serde_json::json!({
                "workload": w.workload.name(), "query": w.query.name(), "rays": w.len(),
                "hit_points": w.hit_points, "light": w.light,
            })).collect::<Vec<_>>(),
            "rows": rows,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{} ({} triangles), {} view, {w}x{h}, seed {:#x}, errors against {}",
        scene.name,
        scene.triangle_count(),
        view.name(),
        args.seed,
        against.name()
    );
    println!(
        "{:<8} {:<28} {:>9} {:>10} {:>9} {:>7} {:>7} {:>6} {:>5}  clock",
        "workload", "method", "rays", "ms", "Mrays/s", "errors", "cracks", "ties", "self"
    );
    for r in &rows {
        if let Some(n) = &r.note {
            println!("{:<8} {:<28} {:>9}  {n}", r.workload, r.method, r.rays);
            continue;
        }
        let (errors, cracks, ties, selfs) = match &r.comparison {
            Some(c) => {
                let (cr, ti) = match (&c.closest, &c.any) {
                    (Some(x), _) => (x.errors_at_edges, x.ties()),
                    (_, Some(a)) => (0, a.edge_ties + a.range_ties),
                    _ => (0, 0),
                };
                (
                    c.errors().to_string(),
                    cr.to_string(),
                    ti.to_string(),
                    c.self_intersections.to_string(),
                )
            }
            None => ("-".into(), "-".into(), "-".into(), "-".into()),
        };
        println!(
            "{:<8} {:<28} {:>9} {:>10.3} {:>9.2} {:>7} {:>7} {:>6} {:>5}  {:?}",
            r.workload,
            r.method,
            r.rays,
            r.median_ms,
            r.mrays_per_s,
            errors,
            cracks,
            ties,
            selfs,
            r.timings.clock
        );
    }
    Ok(())
}

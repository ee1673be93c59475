//! REPORT.md's section on the ray workloads (`report::workload_rows`).

use super::results::{Results, WorkloadRow};
use super::workload_rows::coherence_ratio;
use std::fmt::Write;

const ORDER: [&str; 5] = ["primary", "shadow", "ao", "diffuse", "random"];

fn fmt_rate(r: Option<&WorkloadRow>) -> String {
    match r {
        Some(r) if r.ok() => {
            let flag = if r.round_spread > super::rounds::SPREAD_FLAG {
                " ⚠"
            } else {
                ""
            };
            format!("{:.1}{flag}", r.mrays_per_s)
        }
        Some(r) => r.status.kind().to_string(),
        None => "-".into(),
    }
}

pub fn section(o: &mut String, res: &Results) {
    let rows = &res.workloads;
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(o, "## Ray workloads: which structure wins for which rays\n");
    let _ = writeln!(
        o,
        "Beyond the camera's rays, every ray caster of the list below traces the same seeded ray buffers \
(`render::workload`), made once per scene and view from Embree's primary hits: `shadow` (one any-hit ray per hit \
point toward a random point of a rectangular area light above the scene), `ao` (4 cosine-weighted any-hit rays per hit \
point, {:.1} bounding radii long), `diffuse` (one cosine-weighted closest-hit bounce per hit point, unbounded) and \
`random` (origins uniform in the bounding box, directions uniform on the sphere, one per pixel). Secondary origins are \
offset along the geometric normal by the method of Wächter and Binder (Ray Tracing Gems, 2019). `primary` is the main \
tables' row (the same rays through the camera path). Mrays/s counts rays traced, not pixels; times are the median of \
the interleaved rounds (⚠: round spread over {:.2}). Errors are against Embree per ray (any hit: a different hit/miss; \
closest hit: a different triangle at a different distance), cracks at edges and ties counted apart; *self* counts rays \
whose closest hit is their own origin triangle (Embree's in brackets). *vs oracle* counts the same way against the \
f64 oracle (`cpu-cast:bvh-f64`, which traces the same rays; Embree's own row included): the truth, where Embree \
cracks too. The rasterizers serve primary rays only: their figures are in the main tables.\n",
        render::workload::AO_LENGTH,
        super::rounds::SPREAD_FLAG
    );
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows {
        let k = (r.scene.clone(), r.view.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut methods: Vec<String> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
    let find = |scene: &str, view: &str, m: &str, w: &str| {
        rows.iter()
            .find(|r| r.scene == scene && r.view == view && r.method == m && r.workload == w)
    };
    let _ = writeln!(o, "### Mrays/s by workload\n");
    let _ = writeln!(
        o,
        "| scene | view | method | primary | shadow | ao | diffuse | random | primary / diffuse | primary / random |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|"
    );
    for (scene, view) in &keys {
        for m in &methods {
            if !ORDER.iter().any(|w| find(scene, view, m, w).is_some()) {
                continue;
            }
            let cells: Vec<String> = ORDER
                .iter()
                .map(|w| fmt_rate(find(scene, view, m, w)))
                .collect();
            let ratio = |other: &str| {
                coherence_ratio(rows, scene, view, m, other)
                    .map(|x| format!("{x:.2}"))
                    .unwrap_or_else(|| "-".into())
            };
            let _ = writeln!(
                o,
                "| {scene} | {view} | `{m}` | {} | {} | {} |",
                cells.join(" | "),
                ratio("diffuse"),
                ratio("random")
            );
        }
    }
    let _ = writeln!(
        o,
        "\nAnchors: Aila and Laine (2009, 2012) and Ylitie et al. (2017) measured primary rays 1.8-3.3x faster than diffuse \
rays on the same structure and GPU; Ylitie et al. reported 1,224 Mrays/s diffuse with a compressed 8-wide BVH on a \
Titan X (Pascal).\n"
    );
    let _ = writeln!(o, "### The fastest caster per workload\n");
    let _ = writeln!(o, "| scene | view | workload | fastest GPU caster | Mrays/s | fastest CPU caster | Mrays/s |\n|---|---|---|---|---:|---|---:|");
    for (scene, view) in &keys {
        for w in ORDER {
            let best = |gpu: bool| {
                rows.iter()
                    .filter(|r| {
                        &r.scene == scene
                            && &r.view == view
                            && r.workload == w
                            && r.ok()
                            && r.gpu == gpu
                    })
                    .max_by(|a, b| a.mrays_per_s.total_cmp(&b.mrays_per_s))
            };
            let (g, c) = (best(true), best(false));
            if g.is_none() && c.is_none() {
                continue;
            }
            let cell = |r: Option<&WorkloadRow>| match r {
                Some(r) => (format!("`{}`", r.method), format!("{:.1}", r.mrays_per_s)),
                None => ("-".into(), "-".into()),
            };
            let (gn, gr) = cell(g);
            let (cn, cr) = cell(c);
            let _ = writeln!(o, "| {scene} | {view} | {w} | {gn} | {gr} | {cn} | {cr} |");
        }
    }
    let _ = writeln!(o, "\n### Every workload row\n");
    let _ = writeln!(o, "| scene | view | workload | method | rays | ms (median of rounds) | Mrays/s | spread | errors (at edges) | ties | self (Embree) | vs oracle: errors (at edges) / ties | SM MHz (discarded) |\n|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows.iter().filter(|r| r.workload != "primary") {
        if !r.ok() {
            let _ = writeln!(
                o,
                "| {} | {} | {} | `{}` | {} | {} | | | | | | | |",
                r.scene,
                r.view,
                r.workload,
                r.method,
                r.rays,
                r.status.to_string().replace('|', "/")
            );
            continue;
        }
        let _ = writeln!(
            o,
            "| {} | {} | {} | `{}` | {} | {:.3} | {:.1} | {:.3} | {} ({}) | {} | {} ({}) | {} | {} |",
            r.scene,
            r.view,
            r.workload,
            r.method,
            r.rays,
            r.median_ms,
            r.mrays_per_s,
            r.round_spread,
            r.errors,
            r.errors_at_edges,
            r.ties,
            r.self_intersections,
            r.reference_self_intersections,
            match &r.oracle {
                Some(x) => format!("{} ({}) / {}", x.errors, x.errors_at_edges, x.ties),
                None => "-".into(),
            },
            match r.gpu_clock_mhz {
                Some(m) => format!("{m:.0} ({})", r.discarded_samples),
                None if r.gpu => "not read".into(),
                None => "CPU".into(),
            }
        );
    }
    let _ = writeln!(o);
}

//! REPORT.md, written only from the `Results` of the same run (and the seed's published
//! figures, labelled as such).

use super::results::{Results, Row};
use std::fmt::Write;

/// The seed's renderer rows (Sans & Carmona 2016, Tables II and III, GTX 660 and
/// i7-3770) with the method that reproduces each, and its published milliseconds for
/// Cornell box, dragon, elephant: (row, method, base ms, zoom50 ms).
pub const SEED_ROWS: [(&str, &str, [f64; 3], [f64; 3]); 5] = [
    (
        "CPU rasterization",
        "cpu-raster",
        [11.30, 80.50, 101.30],
        [29.40, 87.70, 126.50],
    ),
    (
        "GPU rasterization (one thread per triangle; its images were wrong)",
        "gpu-raster-triangle",
        [262.50, 354.00, 458.60],
        [900.10, 438.46, 648.56],
    ),
    (
        "OpenGL rasterization",
        "hw-raster",
        [0.39, 1.04, 0.79],
        [0.46, 1.35, 0.83],
    ),
    (
        "CPU ray casting (octree)",
        "cpu-cast:octree-seed",
        [254.00, 270.00, 332.00],
        [334.00, 348.00, 660.00],
    ),
    (
        "GPU ray casting (linear octree)",
        "gpu-cast:octree-seed",
        [5.65, 8.80, 18.10],
        [7.50, 18.24, 47.40],
    ),
];

fn find<'a>(res: &'a Results, scene: &str, view: &str, method: &str) -> Option<&'a Row> {
    res.rows
        .iter()
        .find(|r| r.scene == scene && r.view == view && r.method == method)
}

fn ms(r: Option<&Row>) -> String {
    match r {
        Some(r) if r.ok() => format!("{:.3}", r.render_median_ms),
        Some(r) if r.status.is_skipped() => "skipped".into(),
        Some(r) if r.status.is_not_run() => "not run".into(),
        Some(_) => "failed".into(),
        None => "not run".into(),
    }
}

fn fps(r: Option<&Row>) -> String {
    match r {
        Some(r) if r.ok() && r.fps > 0.0 => format!("{:.1}", r.fps),
        _ => "-".into(),
    }
}

fn seed_table(out: &mut String, res: &Results, view: &str, idx: usize, title: &str) {
    // The seed's three models; our stand-ins are the first three scenes of the run.
    let scenes: Vec<&str> = {
        let mut v: Vec<&str> = Vec::new();
        for r in &res.rows {
            if !v.contains(&r.scene.as_str()) {
                v.push(&r.scene);
            }
        }
        v.into_iter().take(3).collect()
    };
    let _ = writeln!(out, "### {title}\n");
    let mut head = "| renderer (seed's row) | our method |".to_string();
    let mut sep = "|---|---|".to_string();
    for s in &scenes {
        let _ = write!(head, " {s} ms | FPS | seed ms |");
        sep.push_str("---:|---:|---:|");
    }
    let _ = writeln!(out, "{head}\n{sep}");
    for (row, method, base, zoom) in SEED_ROWS {
        let seed = if idx == 0 { base } else { zoom };
        let mut line = format!("| {row} | `{method}` |");
        for (k, s) in scenes.iter().enumerate() {
            let r = find(res, s, view, method);
            let _ = write!(line, " {} | {} | {:.2} |", ms(r), fps(r), seed[k]);
        }
        let _ = writeln!(out, "{line}");
    }
    let _ = writeln!(out);
}

/// The seed's two tables (base and zoom50 views), as in REPORT.md: what `bench report`
/// prints when it ends.
pub fn headline(res: &Results) -> String {
    let mut o = String::new();
    seed_table(&mut o, res, "base", 0, "Table II: base view (ms, FPS)");
    seed_table(&mut o, res, "zoom50", 1, "Table III: zoom 50% (ms, FPS)");
    o
}

/// The stage's short name: the text of a `PlanUse::skipped` / `settings` entry before its
/// reason.
fn short(entry: &str) -> &str {
    entry.split(" (").next().unwrap_or(entry)
}

fn opt_ms(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:.3}"))
}

/// Per scene and view: the analysis, the plan, each renderer's time with the plan on and
/// off and what it left out, and `auto`'s picks with their regret.
fn plan_section(o: &mut String, res: &Results) {
    let _ = writeln!(
        o,
        "## Stage plan: what each renderer leaves out, plan on and off\n"
    );
    let both = res.rows.iter().any(|r| r.plan_off.is_some());
    let _ = writeln!(
        o,
        "Per scene and view, `render::analysis` measures what the scene needs and the stage plan says which stages \
each renderer may leave out; the renderers read it (`render::plan`; the analysis runs once per view, before and \
outside every timed run, its time is given). *Plan on* is the figure of the tables above; *plan off* runs every stage \
(clip and test every triangle against the frustum, no culling, build the structure, default bin and tile sizes) on \
the same renderer{}. *Same bits* compares the two HitBuffers (id, t, u, v) pixel by pixel. `hw-raster` never culls \
(its snapped silhouettes would change pixels) and clips in hardware, so its plan changes nothing; ray casters below \
the structure threshold use brute force. The references (`embree`, `cpu-cast:brute-f64`) run every stage and are \
left out here. The stress rows further down run with the plan off.\n",
        if both { "" } else { " (not run here: `--plan on` or `--plan off`)" }
    );
    for p in &res.plans {
        let _ = writeln!(o, "### {} / {}\n", p.scene, p.view);
        let _ = writeln!(
            o,
            "{} (analysis and plan: {:.2} ms)\n",
            p.analysis, p.analysis_ms
        );
        for line in p.plan.lines() {
            let _ = writeln!(o, "- {line}");
        }
        let _ = writeln!(o);
        let rows: Vec<&Row> = res
            .rows
            .iter()
            .filter(|r| {
                r.scene == p.scene
                    && r.view == p.view
                    && render::Method::parse(&r.method).map_or(true, |m| !m.is_reference())
            })
            .collect();
        if rows.iter().any(|r| r.ok()) {
            let _ = writeln!(
                o,
                "| method | plan | left out / taken from the plan | plan on ms | plan off ms | off / on | same bits |\n|---|---|---|---:|---:|---:|---|"
            );
            for r in rows.iter().filter(|r| r.ok()) {
                let left: Vec<String> = r
                    .plan_use
                    .iter()
                    .flat_map(|u| u.skipped.iter().chain(&u.settings))
                    .map(|e| short(e).to_string())
                    .collect();
                let left = if left.is_empty() {
                    "-".to_string()
                } else {
                    left.join("; ")
                };
                let (off_ms, ratio, same) = match &r.plan_off {
                    Some(off) if off.status.is_ok() => (
                        format!("{:.3}", off.render_median_ms),
                        if r.render_median_ms > 0.0 {
                            format!("{:.2}", off.render_median_ms / r.render_median_ms)
                        } else {
                            "-".into()
                        },
                        if off.differing_pixels == 0 {
                            "yes".to_string()
                        } else {
                            format!("**no: {} px**", off.differing_pixels)
                        },
                    ),
                    Some(off) => (
                        off.status.to_string().replace('|', "/"),
                        "-".into(),
                        "-".into(),
                    ),
                    None => ("-".into(), "-".into(), "-".into()),
                };
                let _ = writeln!(
                    o,
                    "| `{}` | {} | {} | {:.3} | {} | {} | {} |",
                    r.method, r.plan, left, r.render_median_ms, off_ms, ratio, same
                );
            }
            let _ = writeln!(o);
        }
        if !p.auto.is_empty() {
            let _ = writeln!(
                o,
                "| auto's pool | auto's pick (predicted ms) | its ms | `auto` row ms | fastest measured | its ms | regret | candidates measured |\n|---|---|---:|---:|---|---:|---:|---:|"
            );
            for a in &p.auto {
                let _ = writeln!(
                    o,
                    "| {}{} | `{}` ({:.3}) | {} | {} | `{}` | {} | {} | {} of {} |",
                    a.pool,
                    if a.used_here { " (this machine)" } else { "" },
                    a.pick,
                    a.predicted_ms,
                    opt_ms(a.pick_ms),
                    opt_ms(a.auto_row_ms),
                    a.best,
                    opt_ms(a.best_ms),
                    a.regret_pct.map_or("-".into(), |x| format!("{x:.1}%")),
                    a.measured,
                    a.candidates,
                );
            }
            let _ = writeln!(
                o,
                "\nRegret = (pick - fastest) / fastest, the pick's and every candidate's own row (plan on), over the measured candidates of the pool; the `auto` row (where `auto` picks from that pool on this machine) is the same work timed in its own run.\n"
            );
        }
    }
}

pub fn report(res: &Results, plots: &[(String, String)]) -> String {
    let mut o = String::new();
    let m = &res.machine;
    let _ = writeln!(
        o,
        "# Primary visibility: acceleration structures and rasterizers\n"
    );
    if !res.scale_note.is_empty() {
        let _ = writeln!(o, "**Size of this report:** {}.\n", res.scale_note);
    }
    let _ = writeln!(o, "Produced by:\n\n```\n{}\n```\n", res.command);
    let _ = writeln!(o, "- date: {}", m.date_utc);
    let _ = writeln!(o, "- CPU: {} ({} threads), {}", m.cpu, m.cpu_threads, m.os);
    let _ = writeln!(
        o,
        "- GPU: {}, backend {}, driver {}, timestamp queries: {}",
        m.gpu_adapter,
        m.gpu_backend,
        if m.gpu_driver.is_empty() {
            "-"
        } else {
            &m.gpu_driver
        },
        m.gpu_timestamps
    );
    let _ = writeln!(
        o,
        "- image {}x{}, {} interleaved timing rounds per scene, each with up to {} timed runs after {} warm-up runs per row{}\n",
        res.width,
        res.height,
        res.rounds.max(1),
        res.reps,
        res.warmup,
        if res.interrupted {
            "; **the run was interrupted: rows are missing**"
        } else {
            ""
        }
    );
    let _ = writeln!(
        o,
        "## Set-up\n\nEvery method renders the same primary rays (one per pixel centre) or samples the same pixel centres, \
and returns per pixel the triangle id, the distance `t` along the ray (eye-space depth) and the barycentrics. Each \
result is compared pixel by pixel with Intel Embree 4 (`rtcIntersect1`, robust scene flag): *errors* are pixels with a \
different triangle at a different distance, or a hit against a miss; *ties* (counted apart) are different triangles at \
distances within 1e-4 relative (shared edges, coplanar faces) or hit-against-miss at an edge (within 1e-4 barycentric). \
*At edges* counts the errors where Embree's hit grazes an edge and the method went through the crack between two \
triangles to a farther one (f32 Möller–Trumbore is not watertight). Render time is the median of the timed runs: GPU \
methods are timed with GPU timestamp queries around their passes where the adapter has them (clock `gpu-timestamp`), \
else the wall clock around submit and wait; CPU methods with the wall clock. Structure build and upload times are \
listed apart and not included in render time. *Timing rounds:* each scene's methods are timed in interleaved \
rounds; a round runs every method's warm-up and timed frames once, in an order rotated from round to round, so no \
method is always the first GPU row after CPU work; a row's render time is the median of its round medians, and its \
*spread* is the largest round median over the smallest (flagged ⚠ over {spread_flag:.2}). Rows whose frame is long get \
fewer frames per round (at least one). *Clock check:* on an NVIDIA card the SM clock is read through NVML (read only) \
before and after every GPU sample; a sample taken under 75% of the maximum SM clock is discarded and taken again after \
keeping the GPU busy (as nvbench does); without NVML a fixed calibration dispatch runs before each GPU row until it is \
within 3% of its best; on a CPU-emulated adapter the clock is not read. Compare rows of one run on one card only. Views: `base` frames the model's bounding sphere (eye 2.2 radii from \
its centre, 45° vertical field of view); `zoom50` is the seed's Table III view, the camera 50% closer.\n",
        spread_flag = super::rounds::SPREAD_FLAG
    );
    let _ = writeln!(o, "## The seed's tables, reproduced\n");
    let _ = writeln!(
        o,
        "The seed (Sans & Carmona 2016) measured on a GeForce GTX 660 and an i7-3770 at an unstated resolution; its \
figures are shown beside ours as *seed ms*, labelled as the seed's GTX 660 results. Its elephant had 84,698 triangles; \
where the real models are absent, the columns are the built-in stand-ins named in the full table below.\n"
    );
    seed_table(&mut o, res, "base", 0, "Table II: base view (ms, FPS)");
    seed_table(&mut o, res, "zoom50", 1, "Table III: zoom 50% (ms, FPS)");

    let _ = writeln!(o, "## All methods\n");
    let mut scenes: Vec<(&str, &str, usize)> = Vec::new();
    for r in &res.rows {
        if !scenes.iter().any(|s| s.0 == r.scene) {
            scenes.push((&r.scene, &r.scene_label, r.triangles));
        }
    }
    for (scene, label, n) in &scenes {
        let _ = writeln!(o, "### {label} — `{scene}`, {n} triangles\n");
        let _ = writeln!(o, "| method | view | render ms (median of rounds) | IQR ms | round spread | FPS | Mrays/s | build ms | upload ms | structure MiB | errors (at edges) | ties depth/edge | max rel t err | coverage | clock | SM MHz (discarded) |");
        let _ = writeln!(
            o,
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"
        );
        for r in res.rows.iter().filter(|r| r.scene == *scene) {
            if !r.ok() {
                let _ = writeln!(
                    o,
                    "| `{}` | {} | {} | | | | | | | | | | | | | |",
                    r.method,
                    r.view,
                    r.status.to_string().replace('|', "/")
                );
                continue;
            }
            let _ = writeln!(
                o,
                "| `{}` | {} | {:.3} | {:.3} | {} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {} ({}) | {}/{} | {:.2e} | {:.1}% | {} | {} |",
                r.method, r.view, r.render_median_ms, r.render_iqr_ms, spread_cell(r), r.fps, r.mrays_per_s, r.build_ms, r.upload_ms,
                r.structure_bytes as f64 / 1048576.0, r.errors, r.errors_at_edges, r.depth_ties, r.edge_ties, r.max_rel_t_err,
                r.coverage * 100.0, r.clock, clock_cell(r)
            );
        }
        let _ = writeln!(o);
    }
    timing_quality(&mut o, res);
    super::workload_section::section(&mut o, res);
    if !res.sweep.is_empty() {
        let _ = writeln!(o, "## Scaling sweep (built-in sphere, base view)\n");
        let _ = writeln!(
            o,
            "| method | triangles | render ms | build ms | build / Embree's | errors |\n|---|---:|---:|---:|---:|---:|"
        );
        for p in &res.sweep {
            // Build time over Embree's at the same size (its row in the same sweep).
            let ratio = res
                .sweep
                .iter()
                .find(|e| e.method == "embree" && e.triangles == p.triangles && e.build_ms > 0.0)
                .map(|e| format!("{:.2}x", p.build_ms / e.build_ms))
                .unwrap_or_default();
            let _ = writeln!(
                o,
                "| `{}` | {} | {:.3} | {:.2} | {} | {} |",
                p.method, p.triangles, p.render_median_ms, p.build_ms, ratio, p.errors
            );
        }
        let _ = writeln!(o);
    }
    if !res.plans.is_empty() {
        plan_section(&mut o, res);
    }
    if !res.stress.is_empty() {
        let _ = writeln!(o, "## Stress cases ({} per camera)\n", res.stress_size);
        let _ = writeln!(
            o,
            "Built-in, seeded cases that are not friendly (see `render/src/stress.rs` and `bench stress`). Errors are \
counted against the f64 brute-force oracle and against Embree; *leaks* are misses in cases where every ray must hit \
(a closed mesh around the camera, a screen-covering triangle). Times are one cold render per camera.\n"
        );
        let _ = writeln!(
            o,
            "### What breaks\n\n{}",
            super::stress_tables::breaks(&res.stress)
        );
        if !super::stress_tables::variant_pairs(&res.stress).is_empty() {
            let _ = writeln!(
                o,
                "### Intersection variants: the price of robustness\n\n\
Every ray caster runs with Möller–Trumbore in f32 (MT, the default) and with the watertight test of Woop, Benthin \
and Wald 2013 (`+watertight`). Both use the same conservative traversal (Ize 2013: the slab exit distance padded \
by 2 gamma(3), zero direction components handled explicitly, the best t enlarged by `T_MAX_SLACK` before pruning); \
`cpu-cast:bvh-obvhs` keeps obvhs's own, unpadded box test in MT mode and switches to ours in `+watertight` mode. \
On the CPU the watertight test recomputes exactly-zero edge values in f64; WGSL has no f64, so the GPU kernels \
evaluate every edge function as an FMA difference of products in a canonical vertex order (exactly antisymmetric \
across a shared edge, hence watertight). Sums over the stress cases where both variants ran; errors are against \
the f64 oracle.\n\n{}",
                super::stress_tables::variant_table(&res.stress)
            );
        }
        let _ = writeln!(
            o,
            "### All stress rows\n\n{}",
            super::stress_tables::table(&res.stress)
        );
    }
    o.push_str(&super::oracle::section(res));
    if !plots.is_empty() {
        let _ = writeln!(o, "## Plots\n");
        for (file, caption) in plots {
            let _ = writeln!(o, "![{caption}](plots/{file})\n\n*{caption}*\n");
        }
    }
    let notes: Vec<&Row> = res
        .rows
        .iter()
        .filter(|r| !r.notes.is_empty() && r.view == "base")
        .collect();
    if !notes.is_empty() {
        let _ = writeln!(o, "## Method notes\n");
        let mut seen: Vec<String> = Vec::new();
        for r in notes {
            let key = format!("{}{}", r.method, r.notes);
            if seen.contains(&key) {
                continue;
            }
            seen.push(key);
            let _ = writeln!(o, "- `{}` on `{}`: {}", r.method, r.scene, r.notes);
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o, "Every figure above is read from `results.json` of this run (also `results.csv`). Images: `images/`.");
    o
}

/// The round spread of a row, flagged over [`super::rounds::SPREAD_FLAG`].
fn spread_cell(r: &Row) -> String {
    if r.round_medians_ms.is_empty() {
        return "-".into();
    }
    let flag = if r.round_spread > super::rounds::SPREAD_FLAG {
        " ⚠"
    } else {
        ""
    };
    format!("{:.3}{flag}", r.round_spread)
}

/// The median SM clock of a GPU row and its discarded samples, or why there is none.
fn clock_cell(r: &Row) -> String {
    match r.gpu_clock_mhz {
        Some(m) => format!("{m:.0} ({})", r.discarded_samples),
        None if r.gpu => "not read".into(),
        None => format!("CPU, {} threads", r.threads),
    }
}

/// How far the timing can be trusted: rows over the spread flag, discarded samples,
/// the clock readings.
fn timing_quality(o: &mut String, res: &Results) {
    let timed: Vec<&Row> = res
        .rows
        .iter()
        .filter(|r| r.ok() && !r.round_medians_ms.is_empty())
        .collect();
    if timed.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "## Timing quality
"
    );
    let gpu: Vec<&&Row> = timed.iter().filter(|r| r.gpu).collect();
    let flagged: Vec<&&Row> = timed
        .iter()
        .filter(|r| r.round_spread > super::rounds::SPREAD_FLAG)
        .collect();
    let discarded: usize = timed.iter().map(|r| r.discarded_samples).sum();
    let clocks: Vec<f64> = gpu.iter().filter_map(|r| r.gpu_clock_mhz).collect();
    let _ = writeln!(
        o,
        "- {} timed rows ({} GPU), {} rounds each; {} rows have a round spread over {:.2} ({} of them GPU rows).",
        timed.len(),
        gpu.len(),
        res.rounds.max(1),
        flagged.len(),
        super::rounds::SPREAD_FLAG,
        flagged.iter().filter(|r| r.gpu).count()
    );
    if clocks.is_empty() {
        let check = gpu
            .first()
            .map(|r| r.clock_check.clone())
            .unwrap_or_else(|| "no GPU rows".into());
        let _ = writeln!(o, "- GPU clock: {check}.");
    } else {
        let lo = clocks.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = clocks.iter().copied().fold(0.0, f64::max);
        let _ = writeln!(
            o,
            "- GPU SM clock (median per row, NVML): {lo:.0} to {hi:.0} MHz over {} rows; {discarded} samples discarded for a clock under 75% of the maximum and taken again.",
            clocks.len()
        );
    }
    if !flagged.is_empty() {
        let _ = writeln!(
            o,
            "\n| scene | view | method | round medians ms | spread |\n|---|---|---|---|---:|"
        );
        for r in &flagged {
            let _ = writeln!(
                o,
                "| {} | {} | `{}` | {} | {:.3} |",
                r.scene,
                r.view,
                r.method,
                r.round_medians_ms
                    .iter()
                    .map(|m| format!("{m:.3}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                r.round_spread
            );
        }
    }
    let _ = writeln!(o);
}

//! `bench stress`: every stress case (`render::stress`) for every method, as a table on
//! stdout (or JSON), and `stress.json` + `STRESS.md` in the output folder.

use anyhow::{bail, Context, Result};
use render::stress::{self, StressRow};
use render::Method;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Clone)]
pub struct StressArgs {
    /// Image size WxH (some cameras use the next odd size with an exact centre ray).
    #[arg(long, default_value = "160x120")]
    pub size: String,
    /// Comma-separated case names (default: all; see the table for the names).
    #[arg(long)]
    pub cases: Option<String>,
    /// Comma-separated method names (default: every registered method).
    #[arg(long)]
    pub methods: Option<String>,
    /// Print the rows as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Output folder for stress.json and STRESS.md.
    #[arg(long, default_value = "reports/stress-latest")]
    pub out: PathBuf,
    /// See every case from this one view instead of its own cameras: base, zoom50, or a view of --cameras.
    #[arg(long)]
    pub view: Option<String>,
    /// A camera placed by hand replaces every case's own cameras (leaks are then not counted: the view may see the background).
    #[command(flatten)]
    pub cam: crate::camera_flags::CameraFlags,
}

fn opt(v: Option<usize>) -> String {
    v.map_or("-".into(), |x| x.to_string())
}

/// The table of the rows, as Markdown (also printed).
pub fn table(rows: &[StressRow]) -> String {
    let mut s = String::new();
    s.push_str("| case | method | errors vs f64 (hit/miss) | errors vs embree | ties vs f64 | leaks | non-finite | max rel err | ms | status |\n");
    s.push_str("|---|---|---:|---:|---:|---:|---:|---:|---:|---|\n");
    for r in rows {
        let status = r.status.replace('|', "/").replace('\n', " ");
        let _ = writeln!(
            s,
            "| {} | {} | {} ({}) | {} | {} | {} | {} | {:.2e} | {:.1} | {} |",
            r.case,
            r.method,
            opt(r.errors_vs_f64),
            opt(r.hit_miss_vs_f64),
            opt(r.errors_vs_embree),
            opt(r.ties_vs_f64),
            opt(r.leaks),
            r.non_finite,
            r.max_rel_err,
            r.ms,
            status
        );
    }
    s
}

/// Per case, the methods that differ from the f64 oracle, leak, write non-finite
/// values or fail (a Markdown list); cases where every method agrees are named at the end.
pub fn breaks(rows: &[StressRow]) -> String {
    let mut s = String::new();
    let mut clean = Vec::new();
    let mut cases: Vec<&str> = Vec::new();
    for r in rows {
        if !cases.contains(&r.case.as_str()) {
            cases.push(&r.case);
        }
    }
    for case in cases {
        let bad: Vec<String> = rows
            .iter()
            .filter(|r| r.case == case)
            .filter_map(|r| {
                let mut what = Vec::new();
                if !r.ok() && !r.status.starts_with("skipped") {
                    what.push(r.status.clone());
                }
                if let Some(e) = r.errors_vs_f64.filter(|&e| e > 0) {
                    what.push(format!(
                        "{e} errors vs f64 ({:.2}% of {} pixels, {} hit/miss, max rel err {:.2e})",
                        100.0 * e as f64 / r.pixels.max(1) as f64,
                        r.pixels,
                        r.hit_miss_vs_f64.unwrap_or(0),
                        r.max_rel_err
                    ));
                }
                if let Some(l) = r.leaks.filter(|&l| l > 0) {
                    what.push(format!("{l} leaks"));
                }
                if r.non_finite > 0 {
                    what.push(format!("{} NaN/inf values", r.non_finite));
                }
                (!what.is_empty()).then(|| format!("`{}`: {}", r.method, what.join(", ")))
            })
            .collect();
        if bad.is_empty() {
            clean.push(case);
        } else {
            let _ = writeln!(s, "- **{case}**: {}", bad.join("; "));
        }
    }
    if !clean.is_empty() {
        let _ = writeln!(
            s,
            "- every method agrees with the f64 oracle (ties aside) on: {}",
            clean.join(", ")
        );
    }
    s
}

pub fn run(args: &StressArgs) -> Result<()> {
    let (w, h) = crate::args::parse_size(&args.size)?;
    let methods: Vec<Method> = match &args.methods {
        Some(list) => list
            .split(',')
            .map(|m| Method::parse(m.trim()))
            .collect::<Result<_>>()?,
        None => Method::all(),
    };
    let names: Vec<String> = match &args.cases {
        Some(list) => {
            let known = stress::case_names();
            let v: Vec<String> = list.split(',').map(|c| c.trim().to_string()).collect();
            for c in &v {
                if !known.contains(&c.as_str()) {
                    bail!(
                        "unknown stress case '{c}'; the cases are: {}",
                        known.join(", ")
                    );
                }
            }
            v
        }
        None => stress::case_names().into_iter().map(String::from).collect(),
    };
    let req = args.cam.request(args.view.clone());
    // The one camera that replaces each case's own, when one was asked for.
    let replace = if args.view.is_some() || req.free_view()?.is_some() {
        Some(req.select("stress")?)
    } else {
        None
    };
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    for name in &names {
        let Some(mut case) = stress::build_case(name, w, h) else {
            eprintln!("{name}: not available here (assets folder not found), skipped");
            continue;
        };
        if let Some(v) = &replace {
            case.cameras = vec![v.camera(&case.scene, w, h)];
            case.closed_inside = false;
            case.notes = format!(
                "{} (seen from the view '{}' instead of its own cameras)",
                case.notes, v.name
            );
        }
        eprintln!(
            "{}: {} triangles, {} camera(s){}",
            case.name,
            case.scene.triangle_count(),
            case.cameras.len(),
            if case.closed_inside {
                ", every ray must hit"
            } else {
                ""
            }
        );
        notes.push((
            case.name.clone(),
            case.scene.triangle_count(),
            case.cameras.len(),
            case.closed_inside,
            case.notes.clone(),
        ));
        rows.extend(stress::run_case(&case, &methods));
    }
    let md_table = table(&rows);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{md_table}");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let json = serde_json::json!({
        "width": w, "height": h, "seed": stress::SEED,
        "tie_rel_t": render::hitbuffer::TIE_REL_T, "tie_edge_bary": render::hitbuffer::TIE_EDGE_BARY,
        "cases": notes.iter().map(|(n, t, c, ci, no)| serde_json::json!({
            "name": n, "triangles": t, "cameras": c, "closed_inside": ci, "notes": no})).collect::<Vec<_>>(),
        "rows": rows,
    });
    let jp = args.out.join("stress.json");
    std::fs::write(&jp, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("{}: cannot write", jp.display()))?;
    let mut md = String::new();
    let _ = writeln!(md, "# Stress cases\n\nImage {w}x{h} per camera; figures summed over each case's cameras. References: the f64 brute-force caster (`cpu-cast:brute-f64`) and Embree (robust flag). Ties and errors as in `render::hitbuffer::compare`; *leaks* are misses in cases where every ray must hit; *max rel err* is the largest `|t - t_f64| / t_f64` where both hit; *ms* is one render per camera, wall clock, after a cold prepare.\n");
    md.push_str("## Cases\n\n| case | triangles | cameras | every ray hits | what |\n|---|---:|---:|---|---|\n");
    for (n, t, c, ci, no) in &notes {
        let _ = writeln!(
            md,
            "| {n} | {t} | {c} | {} | {no} |",
            if *ci { "yes" } else { "no" }
        );
    }
    md.push_str("\n## What breaks\n\n");
    md.push_str(&breaks(&rows));
    md.push_str("\n## Results\n\n");
    md.push_str(&md_table);
    let mp = args.out.join("STRESS.md");
    std::fs::write(&mp, md).with_context(|| format!("{}: cannot write", mp.display()))?;
    let failed = rows
        .iter()
        .filter(|r| !r.ok() && !r.status.starts_with("skipped"))
        .count();
    eprintln!(
        "{} rows, {} failed; wrote {} and {}",
        rows.len(),
        failed,
        jp.display(),
        mp.display()
    );
    Ok(())
}

/// One ray caster's two intersection variants summed over the stress cases where both
/// ran (`ok`): the price of robustness.
#[derive(Clone, Debug)]
pub struct VariantPair {
    /// The Möller–Trumbore method name (`cpu-cast:bvh`); the other is `<base>+watertight`.
    pub base: String,
    pub cases: usize,
    /// [Möller–Trumbore, watertight]: errors against the f64 oracle.
    pub errors: [usize; 2],
    /// [Möller–Trumbore, watertight]: leaks (misses where every ray must hit).
    pub leaks: [usize; 2],
    /// [Möller–Trumbore, watertight]: summed run time, ms.
    pub ms: [f64; 2],
}

/// The [`VariantPair`] of every ray caster that has stress rows for both variants.
pub fn variant_pairs(rows: &[StressRow]) -> Vec<VariantPair> {
    use render::accel::intersect::Isect;
    // The Möller–Trumbore casters (the references have no f32 triangle test).
    let mut bases: Vec<(&str, Method)> = Vec::new();
    let mut cases: Vec<&str> = Vec::new();
    for r in rows {
        if let Ok(m) = Method::parse(&r.method) {
            if m.isect() == Some(Isect::MollerTrumbore)
                && !m.is_reference()
                && !bases.iter().any(|(b, _)| *b == r.method)
            {
                bases.push((&r.method, m));
            }
        }
        if !cases.contains(&r.case.as_str()) {
            cases.push(&r.case);
        }
    }
    let find = |m: &str, case: &str| {
        rows.iter()
            .find(|r| r.method == m && r.case == case && r.ok())
    };
    bases
        .into_iter()
        .filter_map(|(b, m)| {
            let wt = m.with_isect(Isect::Watertight)?.name();
            let mut p = VariantPair {
                base: b.to_string(),
                cases: 0,
                errors: [0; 2],
                leaks: [0; 2],
                ms: [0.0; 2],
            };
            for case in &cases {
                let (Some(a), Some(w)) = (find(b, case), find(&wt, case)) else {
                    continue;
                };
                p.cases += 1;
                for (k, r) in [a, w].into_iter().enumerate() {
                    p.errors[k] += r.errors_vs_f64.unwrap_or(0);
                    p.leaks[k] += r.leaks.unwrap_or(0);
                    p.ms[k] += r.ms;
                }
            }
            (p.cases > 0).then_some(p)
        })
        .collect()
}

/// The variant pairs as a Markdown table.
pub fn variant_table(rows: &[StressRow]) -> String {
    let mut s = String::from(
        "| caster | cases | errors MT | leaks MT | ms MT | errors +watertight | leaks +watertight | ms +watertight | time ratio |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for p in variant_pairs(rows) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.1} | {} | {} | {:.1} | {:.2} |",
            p.base,
            p.cases,
            p.errors[0],
            p.leaks[0],
            p.ms[0],
            p.errors[1],
            p.leaks[1],
            p.ms[1],
            p.ms[1] / p.ms[0].max(1e-9)
        );
    }
    s
}

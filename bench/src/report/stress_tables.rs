//! The stress tables (`bench stress` and the report's stress section): every row, what
//! breaks per case, and the Möller–Trumbore / watertight pairs of each ray caster.

use super::row_status::RowStatus;
use render::stress::StressRow;
use render::Method;
use std::fmt::Write as _;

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
                if !r.ok() && !RowStatus::parse(&r.status).is_skipped() {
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

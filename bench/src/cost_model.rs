//! `bench fit-cost-model`: fits `auto`'s cost model from a report's results.json.
//!
//! Per method, `predicted_ms = a + b * triangles + c * covered_pixels` (covered pixels =
//! the row's measured coverage x width x height) by least squares on the *relative*
//! error, i.e. minimising sum((predicted / measured - 1)^2) — close to a fit on log
//! scale, so a 0.5 ms row weighs as much as a 500 ms one, while the model stays linear
//! in its coefficients. The coefficients are constrained to be >= 0 (a time cannot fall
//! with more triangles or pixels): every subset of {a, b, c} is solved and the best
//! feasible one kept. Rows with status other than "ok" are left out, and so are methods
//! measured on fewer than 3 distinct triangle counts.
//!
//! Printed and stored: per method the R² of log(predicted) against log(measured) and
//! the mean relative error, and per (scene, view) the regret of the model's pick (GPU
//! candidates, CPU candidates, as `auto` picks them) against the measured fastest. The
//! regret is in-sample (the same rows fitted the model) and uses the measured
//! coverage, where `auto` uses the analysis's estimate. All rows of a report share one
//! image size, so the constant `a` also holds the cost that grows with the image;
//! `auto` scales it by the pixel count for other sizes (`CostModel::predict_ms`).

use crate::report::results::{Results, Row};
use anyhow::{bail, Context, Result};
use render::analysis::{CostModel, MethodCost};
use std::collections::BTreeMap;
use std::path::Path;

#[derive(clap::Args, Clone)]
pub struct FitArgs {
    /// The results.json of a report run.
    #[arg(long)]
    pub from: std::path::PathBuf,
    /// Where to write the model.
    #[arg(long, default_value = "assets/cost_model.json")]
    pub out: std::path::PathBuf,
    /// Also measure the fitted model's regret on another run's results.json (out of
    /// sample: rows the fit did not see).
    #[arg(long)]
    pub evaluate: Option<std::path::PathBuf>,
}

fn load_ok_rows(path: &Path) -> Result<Results> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a results file", path.display()))
}

fn ok_rows(res: &Results) -> Vec<&Row> {
    res.rows
        .iter()
        .filter(|r| r.ok() && r.render_median_ms > 0.0 && r.method != "auto")
        .collect()
}

/// A method measured on fewer distinct triangle counts is left out of the model (and
/// so never picked): its triangle coefficient could not be told from the constant.
const MIN_DISTINCT_TRIANGLE_COUNTS: usize = 3;

fn covered(r: &Row) -> f64 {
    r.coverage * r.width as f64 * r.height as f64
}

/// Solves the small symmetric system `m x = v` by Gaussian elimination with partial
/// pivoting; None when singular.
fn solve(mut m: Vec<Vec<f64>>, mut v: Vec<f64>) -> Option<Vec<f64>> {
    let n = v.len();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[piv][col].abs() < 1e-12 {
            return None;
        }
        m.swap(col, piv);
        v.swap(col, piv);
        for row in col + 1..n {
            let f = m[row][col] / m[col][col];
            // `k` indexes two rows of `m`, one of them written
            #[allow(clippy::needless_range_loop)]
            for k in col..n {
                m[row][k] -= f * m[col][k];
            }
            v[row] -= f * v[col];
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| m[i][k] * x[k]).sum();
        x[i] = (v[i] - s) / m[i][i];
    }
    Some(x)
}

/// Non-negative relative least squares of y over the columns of `x` (rows x 3).
fn fit(x: &[[f64; 3]], y: &[f64]) -> [f64; 3] {
    // Columns scaled to a max of 1 so the normal equations are well conditioned.
    let mut scale = [0.0f64; 3];
    for r in x {
        for k in 0..3 {
            scale[k] = scale[k].max(r[k].abs());
        }
    }
    let mut best = ([0.0; 3], f64::INFINITY);
    for mask in 1u32..8 {
        let cols: Vec<usize> = (0..3)
            .filter(|k| mask & (1 << k) != 0 && scale[*k] > 0.0)
            .collect();
        if cols.is_empty() || cols.len() != (mask.count_ones() as usize) {
            continue;
        }
        // Rows weighted by 1/y: minimise sum((x.c - y)/y)^2.
        let n = cols.len();
        let mut m = vec![vec![0.0; n]; n];
        let mut v = vec![0.0; n];
        for (r, &yy) in x.iter().zip(y) {
            let w = 1.0 / (yy * yy);
            for i in 0..n {
                let xi = r[cols[i]] / scale[cols[i]];
                v[i] += w * xi * yy;
                for j in 0..n {
                    m[i][j] += w * xi * r[cols[j]] / scale[cols[j]];
                }
            }
        }
        let Some(sol) = solve(m, v) else { continue };
        if sol.iter().any(|&s| s < 0.0) {
            continue;
        }
        let mut c = [0.0; 3];
        for (i, &k) in cols.iter().enumerate() {
            c[k] = sol[i] / scale[k];
        }
        let err: f64 = x
            .iter()
            .zip(y)
            .map(|(r, &yy)| ((c[0] * r[0] + c[1] * r[1] + c[2] * r[2]) / yy - 1.0).powi(2))
            .sum();
        if err < best.1 {
            best = (c, err);
        }
    }
    best.0
}

fn r2_log(pred: &[f64], y: &[f64]) -> f64 {
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let mean = ly.iter().sum::<f64>() / ly.len() as f64;
    let tot: f64 = ly.iter().map(|v| (v - mean).powi(2)).sum();
    let res: f64 = pred
        .iter()
        .zip(&ly)
        .map(|(p, l)| (p.max(1e-9).ln() - l).powi(2))
        .sum();
    if tot > 0.0 {
        1.0 - res / tot
    } else {
        f64::NAN
    }
}

pub fn run(args: &FitArgs) -> Result<()> {
    let res = load_ok_rows(&args.from)?;
    let ok = ok_rows(&res);
    if ok.is_empty() {
        bail!("{}: no rows with status ok", args.from.display());
    }
    let mut by_method: BTreeMap<&str, Vec<&Row>> = BTreeMap::new();
    for r in &ok {
        by_method.entry(r.method.as_str()).or_default().push(r);
    }
    let mut methods = Vec::new();
    println!(
        "{:<22} {:>4} {:>11} {:>11} {:>11} {:>8} {:>9}",
        "method", "rows", "a ms", "b ms/tri", "c ms/px", "R2(log)", "mean|rel|"
    );
    for (name, rows) in &by_method {
        let mut counts: Vec<usize> = rows.iter().map(|r| r.triangles).collect();
        counts.sort_unstable();
        counts.dedup();
        if counts.len() < MIN_DISTINCT_TRIANGLE_COUNTS {
            println!(
                "{name:<22} {:>4} not fitted: {} distinct triangle count(s), the triangle term would be unknown (e.g. brute force measured on the Cornell box only)",
                rows.len(),
                counts.len()
            );
            continue;
        }
        let x: Vec<[f64; 3]> = rows
            .iter()
            .map(|r| [1.0, r.triangles as f64, covered(r)])
            .collect();
        let y: Vec<f64> = rows.iter().map(|r| r.render_median_ms).collect();
        let [a, b, c] = fit(&x, &y);
        let pred: Vec<f64> = x.iter().map(|r| a + b * r[1] + c * r[2]).collect();
        let r2 = r2_log(&pred, &y);
        let rel = pred
            .iter()
            .zip(&y)
            .map(|(p, y)| (p / y - 1.0).abs())
            .sum::<f64>()
            / y.len() as f64;
        println!(
            "{:<22} {:>4} {:>11.4e} {:>11.4e} {:>11.4e} {:>8.3} {:>8.1}%",
            name,
            rows.len(),
            a,
            b,
            c,
            r2,
            rel * 100.0
        );
        methods.push(MethodCost {
            method: name.to_string(),
            gpu: rows[0].gpu,
            a,
            b,
            c,
            rows: rows.len(),
            r2_log: r2,
            mean_abs_rel_err: rel,
        });
    }
    let mut model = CostModel {
        source: args.from.display().to_string(),
        gpu_adapter: res.machine.gpu_adapter.clone(),
        cpu: res.machine.cpu.clone(),
        width: res.width,
        height: res.height,
        fit: "per method predicted_ms = a + b*triangles + c*covered_pixels; non-negative least squares on relative error (rows weighted 1/measured^2); covered_pixels = measured coverage x width x height".into(),
        methods,
        regret_gpu_mean_pct: 0.0,
        regret_gpu_max_pct: 0.0,
        regret_cpu_mean_pct: 0.0,
        regret_cpu_max_pct: 0.0,
    };
    for gpu in [true, false] {
        let (mean, max) = regret(&model, &ok, gpu);
        if gpu {
            (model.regret_gpu_mean_pct, model.regret_gpu_max_pct) = (mean, max);
        } else {
            (model.regret_cpu_mean_pct, model.regret_cpu_max_pct) = (mean, max);
        }
    }
    if let Some(other) = &args.evaluate {
        let res_b = load_ok_rows(other)?;
        let ok_b = ok_rows(&res_b);
        println!(
            "\nout of sample: the model fitted on {} picking on {} ({} rows)",
            args.from.display(),
            other.display(),
            ok_b.len()
        );
        for gpu in [true, false] {
            regret(&model, &ok_b, gpu);
        }
    }
    write(&model, &args.out)
}

/// Prints, per (scene, view), the pick against the measured fastest; returns the mean
/// and max regret in % over the pairs where the pick was measured.
fn regret(model: &CostModel, ok: &[&Row], gpu: bool) -> (f64, f64) {
    let mut pairs: BTreeMap<(&str, &str), Vec<&Row>> = BTreeMap::new();
    for r in ok {
        pairs
            .entry((r.scene.as_str(), r.view.as_str()))
            .or_default()
            .push(r);
    }
    println!(
        "\n{} candidates: pick (predicted ms, measured ms) vs measured fastest",
        if gpu { "GPU" } else { "CPU" }
    );
    let mut regrets = Vec::new();
    for ((scene, view), rows) in &pairs {
        let (tris, px) = (rows[0].triangles as f64, covered(rows[0]));
        let pixels = rows[0].width as f64 * rows[0].height as f64;
        let pred = render::auto::predictions_for(model, tris, px, pixels, gpu);
        let Some(&(pick, pred_ms)) = pred.first() else {
            continue;
        };
        let measured = |name: &str| {
            rows.iter()
                .find(|r| r.method == name)
                .map(|r| r.render_median_ms)
        };
        let best = pred
            .iter()
            .filter_map(|(m, _)| measured(&m.name()).map(|t| (m.name(), t)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((best_name, best_ms)) = best else {
            continue;
        };
        match measured(&pick.name()) {
            Some(t) => {
                let reg = (t / best_ms - 1.0) * 100.0;
                regrets.push(reg);
                println!(
                    "  {scene:<18} {view:<6} {:<22} ({pred_ms:>9.3}, {t:>9.3})  best {best_name:<22} {best_ms:>9.3}  regret {reg:>6.1}%",
                    pick.name()
                );
            }
            None => println!(
                "  {scene:<18} {view:<6} {:<22} ({pred_ms:>9.3}, not measured)  best {best_name:<22} {best_ms:>9.3}",
                pick.name()
            ),
        }
    }
    let mean = regrets.iter().sum::<f64>() / regrets.len().max(1) as f64;
    let max = regrets.iter().cloned().fold(0.0, f64::max);
    println!(
        "  regret over {} pairs: mean {mean:.1}%, max {max:.1}%",
        regrets.len()
    );
    (mean, max)
}

fn write(model: &CostModel, out: &Path) -> Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    std::fs::write(out, serde_json::to_string_pretty(model)? + "\n")
        .with_context(|| format!("{}: cannot write", out.display()))?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_exact_nonnegative_coefficients() {
        let x: Vec<[f64; 3]> = [
            (32.0, 1e6),
            (1e5, 3e5),
            (4e4, 8e5),
            (7e4, 2e6),
            (1.3e4, 5e5),
        ]
        .iter()
        .map(|&(t, p)| [1.0, t, p])
        .collect();
        let y: Vec<f64> = x.iter().map(|r| 0.2 + 3e-5 * r[1] + 7e-8 * r[2]).collect();
        let c = fit(&x, &y);
        for (got, want) in c.iter().zip([0.2, 3e-5, 7e-8]) {
            assert!((got / want - 1.0).abs() < 1e-6, "{c:?}");
        }
    }

    #[test]
    fn fit_never_returns_a_negative_coefficient() {
        // Time falling with triangles: the unconstrained fit would make b < 0.
        let x: Vec<[f64; 3]> = [(10.0, 1e6), (1e3, 1e6), (1e5, 1e6)]
            .iter()
            .map(|&(t, p)| [1.0, t, p])
            .collect();
        let y = [5.0, 4.0, 3.0];
        let c = fit(&x, &y);
        assert!(c.iter().all(|&v| v >= 0.0), "{c:?}");
        assert!(c[1] == 0.0, "{c:?}");
    }
}

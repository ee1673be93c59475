//! `bench repro A/results.json B/results.json [--tolerance 0.05]`: two report runs
//! compared row by row. Every row timed in both is printed with the ratio of its
//! figures (B over A); the command fails when a GPU row differs by more than the
//! tolerance either way. CPU rows are printed but never fail it: the device machine's
//! CPU is shared with other work.

use crate::report::results::{Results, Row};
use anyhow::{Context, Result};
use std::fmt::Write;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Clone, Debug)]
pub struct ReproArgs {
    /// The first run's results.json (or its folder).
    pub a: PathBuf,
    /// The second run's results.json (or its folder).
    pub b: PathBuf,
    /// Largest relative difference a GPU row may show: it fails when
    /// max(B/A, A/B) - 1 is over this.
    #[arg(long, default_value_t = 0.05)]
    pub tolerance: f64,
    /// Also write the comparison as Markdown to this file.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
}

/// One row timed in both runs (the main figure, or its plan-off twin).
#[derive(Clone, Debug, PartialEq)]
pub struct Pair {
    pub scene: String,
    pub view: String,
    pub method: String,
    pub gpu: bool,
    pub a_ms: f64,
    pub b_ms: f64,
    pub a_spread: f64,
    pub b_spread: f64,
}

impl Pair {
    pub fn ratio(&self) -> f64 {
        self.b_ms / self.a_ms
    }
    /// max(B/A, A/B) - 1: how far apart the two runs are, either way.
    pub fn difference(&self) -> f64 {
        let r = self.ratio();
        r.max(1.0 / r) - 1.0
    }
}

/// What the two runs have in common and where they differ.
#[derive(Clone, Debug, Default)]
pub struct Comparison {
    pub pairs: Vec<Pair>,
    /// Rows timed in one run only (scene / view / method).
    pub only_a: Vec<String>,
    pub only_b: Vec<String>,
}

impl Comparison {
    // not `> tolerance`: a NaN difference fails too
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn failing(&self, tolerance: f64) -> Vec<&Pair> {
        self.pairs
            .iter()
            .filter(|p| p.gpu && !(p.difference() <= tolerance))
            .collect()
    }
}

fn key(r: &Row) -> String {
    format!("{} / {} / {}", r.scene, r.view, r.method)
}

fn timed(r: &Row) -> bool {
    r.ok() && r.render_median_ms > 0.0
}

/// Pairs up the timed rows of `a` and `b` by scene, view and method (plan-off twins as
/// the method with " (plan off)").
pub fn compare(a: &Results, b: &Results) -> Comparison {
    let mut c = Comparison::default();
    for ra in a.rows.iter().filter(|r| timed(r)) {
        let Some(rb) = b.rows.iter().find(|r| timed(r) && key(r) == key(ra)) else {
            c.only_a.push(key(ra));
            continue;
        };
        c.pairs.push(Pair {
            scene: ra.scene.clone(),
            view: ra.view.clone(),
            method: ra.method.clone(),
            gpu: ra.gpu,
            a_ms: ra.render_median_ms,
            b_ms: rb.render_median_ms,
            a_spread: ra.round_spread,
            b_spread: rb.round_spread,
        });
        let off = |r: &Row| {
            r.plan_off
                .as_ref()
                .filter(|p| p.status.is_ok() && p.render_median_ms > 0.0)
                .cloned()
        };
        if let (Some(pa), Some(pb)) = (off(ra), off(rb)) {
            c.pairs.push(Pair {
                scene: ra.scene.clone(),
                view: ra.view.clone(),
                method: format!("{} (plan off)", ra.method),
                gpu: ra.gpu,
                a_ms: pa.render_median_ms,
                b_ms: pb.render_median_ms,
                a_spread: pa.round_spread,
                b_spread: pb.round_spread,
            });
        }
    }
    for rb in b.rows.iter().filter(|r| timed(r)) {
        if !a.rows.iter().any(|r| timed(r) && key(r) == key(rb)) {
            c.only_b.push(key(rb));
        }
    }
    c
}

/// The comparison as a Markdown table, with a summary line.
pub fn table(c: &Comparison, tolerance: f64) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "| scene | view | method | GPU | A ms | B ms | B/A | spread A | spread B | within {:.0}% |",
        tolerance * 100.0
    );
    let _ = writeln!(o, "|---|---|---|---|---:|---:|---:|---:|---:|---|");
    for p in &c.pairs {
        let within = p.difference() <= tolerance;
        let _ = writeln!(
            o,
            "| {} | {} | `{}` | {} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} | {} |",
            p.scene,
            p.view,
            p.method,
            if p.gpu { "yes" } else { "no" },
            p.a_ms,
            p.b_ms,
            p.ratio(),
            p.a_spread,
            p.b_spread,
            match (within, p.gpu) {
                (true, _) => "yes",
                (false, true) => "**NO**",
                (false, false) => "no (CPU row: not counted)",
            }
        );
    }
    let gpu: Vec<&Pair> = c.pairs.iter().filter(|p| p.gpu).collect();
    let cpu: Vec<&Pair> = c.pairs.iter().filter(|p| !p.gpu).collect();
    let worst = |v: &[&Pair]| v.iter().map(|p| p.difference()).fold(0.0, f64::max);
    let within = |v: &[&Pair], t: f64| v.iter().filter(|p| p.difference() <= t).count();
    let _ = writeln!(
        o,
        "\n{} GPU rows: {} within {:.0}%, {} within 2%, {} within 1%; largest difference {:.1}%. {} CPU rows (not counted): {} within {:.0}%, largest difference {:.1}%.",
        gpu.len(),
        within(&gpu, tolerance),
        tolerance * 100.0,
        within(&gpu, 0.02),
        within(&gpu, 0.01),
        worst(&gpu) * 100.0,
        cpu.len(),
        within(&cpu, tolerance),
        tolerance * 100.0,
        worst(&cpu) * 100.0,
    );
    if !c.only_a.is_empty() || !c.only_b.is_empty() {
        let _ = writeln!(
            o,
            "\nTimed in one run only: A {:?}; B {:?}.",
            c.only_a, c.only_b
        );
    }
    o
}

fn load(p: &Path) -> Result<Results> {
    let file = if p.is_dir() {
        p.join("results.json")
    } else {
        p.to_path_buf()
    };
    let text = std::fs::read_to_string(&file)
        .with_context(|| format!("{}: cannot read", file.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a results file", file.display()))
}

/// Runs the command; returns whether every GPU row is within the tolerance.
pub fn run(args: &ReproArgs) -> Result<bool> {
    // not `< 0.0`: a NaN tolerance is rejected too
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(args.tolerance >= 0.0) {
        anyhow::bail!("--tolerance {}: must be 0 or more", args.tolerance);
    }
    let a = load(&args.a)?;
    let b = load(&args.b)?;
    let c = compare(&a, &b);
    let mut text = format!(
        "A: {} ({}, {})\nB: {} ({}, {})\n\n",
        args.a.display(),
        a.machine.gpu_adapter,
        a.machine.date_utc,
        args.b.display(),
        b.machine.gpu_adapter,
        b.machine.date_utc
    );
    if a.machine.gpu_adapter != b.machine.gpu_adapter {
        text.push_str(
            "**The two runs used different GPUs: their GPU rows are not comparable.**\n\n",
        );
    }
    text.push_str(&table(&c, args.tolerance));
    let failing = c.failing(args.tolerance);
    if c.pairs.is_empty() {
        text.push_str("\nNo row was timed in both runs.\n");
    }
    print!("{text}");
    if let Some(md) = &args.markdown {
        std::fs::write(md, &text).with_context(|| format!("{}: cannot write", md.display()))?;
    }
    if !failing.is_empty() {
        eprintln!(
            "repro: {} GPU rows differ by more than {:.0}%",
            failing.len(),
            args.tolerance * 100.0
        );
    }
    Ok(failing.is_empty() && !c.pairs.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::rounds;

    fn row(method: &str, gpu: bool, round_medians: &[f64]) -> Row {
        Row {
            scene: "dragon".into(),
            view: "base".into(),
            method: method.into(),
            gpu,
            status: crate::report::row_status::RowStatus::Ok,
            render_median_ms: rounds::median_of_medians(round_medians),
            round_spread: rounds::spread(round_medians),
            round_medians_ms: round_medians.to_vec(),
            ..Default::default()
        }
    }

    fn results(rows: Vec<Row>) -> Results {
        Results {
            rows,
            ..Default::default()
        }
    }

    #[test]
    fn one_slow_round_does_not_fail_a_run_but_a_slow_run_does() {
        let a = results(vec![
            row("gpu-cast:bvh", true, &[0.336, 0.335, 0.337, 0.336, 0.338]),
            row("cpu-cast:bvh", false, &[60.0, 61.0, 59.0, 60.5, 60.2]),
            row("hw-raster", true, &[0.69, 0.70, 0.69, 0.68, 0.69]),
        ]);
        // Run B: an injected slow round in gpu-cast:bvh (the median of medians keeps
        // it out), the CPU 13% slower (never counted), hw-raster 4% slower.
        let b = results(vec![
            row("gpu-cast:bvh", true, &[1.290, 0.336, 0.337, 0.335, 0.336]),
            row("cpu-cast:bvh", false, &[68.0, 67.5, 69.0, 68.2, 68.0]),
            row("hw-raster", true, &[0.72, 0.72, 0.71, 0.72, 0.72]),
        ]);
        let c = compare(&a, &b);
        assert_eq!(c.pairs.len(), 3);
        assert!(c.failing(0.05).is_empty(), "{:?}", c.failing(0.05));
        assert!(b.rows[0].round_spread > rounds::SPREAD_FLAG);
        // hw-raster's 4.3% fails a 2% tolerance; the CPU row never fails.
        let f = c.failing(0.02);
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].method, "hw-raster");
        // A whole run slow (every round) fails, either way round.
        let slow = results(vec![row(
            "gpu-cast:bvh",
            true,
            &[1.29, 1.04, 1.3, 1.2, 1.25],
        )]);
        assert_eq!(compare(&a, &slow).failing(0.05).len(), 1);
        assert_eq!(compare(&slow, &a).failing(0.05).len(), 1);
        let t = table(&c, 0.05);
        assert!(
            t.contains("| dragon | base | `gpu-cast:bvh` | yes |"),
            "{t}"
        );
        assert!(t.contains("2 GPU rows: 2 within 5%"), "{t}");
    }

    #[test]
    fn rows_in_one_run_only_are_listed_and_failed_rows_left_out() {
        let a = results(vec![
            row("gpu-cast:bvh", true, &[0.3]),
            row("gpu-cast:kdtree", true, &[0.5]),
        ]);
        let mut failed = row("gpu-cast:kdtree", true, &[0.5]);
        failed.status = crate::report::row_status::RowStatus::Failed("no GPU adapter".into());
        let b = results(vec![row("gpu-cast:bvh", true, &[0.3]), failed]);
        let c = compare(&a, &b);
        assert_eq!(c.pairs.len(), 1);
        assert_eq!(
            c.only_a,
            vec!["dragon / base / gpu-cast:kdtree".to_string()]
        );
        assert!(c.only_b.is_empty());
    }
}

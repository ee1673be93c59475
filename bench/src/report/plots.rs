//! SVG plots (plotters): time per method, error against run time, time against triangle
//! count, build time against render time, and the price of robustness (stress-case
//! errors against run time per intersection variant). Returns (file, caption) pairs.

use super::results::Results;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// plotters (ab_glyph) lays text out with a registered TTF font: DejaVu Sans from the
/// `fonts-dejavu-core` package that scripts/setup.sh installs.
fn register_font() -> Result<()> {
    static ONCE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        let env = std::env::var("ACCEL_FONT").ok();
        for p in env.iter().map(|s| s.as_str()).chain(FONT_PATHS) {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                    .map_err(|_| format!("{p}: not a usable TTF font"));
            }
        }
        Err(format!(
            "no font found (looked for $ACCEL_FONT, {}; install fonts-dejavu-core)",
            FONT_PATHS.join(", ")
        ))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

fn range_log(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in vals.filter(|v| *v > 0.0 && v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    (lo / 2.0, hi * 2.0)
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot: {e:?}")
}

pub fn draw_all(res: &Results, dir: &Path) -> Result<Vec<(String, String)>> {
    register_font()?;
    let mut out = Vec::new();
    out.push(time_per_method(res, &dir.join("time_per_method.svg"))?);
    out.push(error_vs_time(res, &dir.join("error_vs_time.svg"))?);
    if !res.sweep.is_empty() {
        out.push(scaling(res, &dir.join("scaling.svg"))?);
    }
    out.push(build_vs_render(res, &dir.join("build_vs_render.svg"))?);
    if let Some(p) = robustness_price(res, &dir.join("robustness_price.svg"))? {
        out.push(p);
    }
    if let Some(p) = super::plot_workloads::workloads(res, &dir.join("workloads.svg"))? {
        out.push(p);
    }
    Ok(out)
}

fn scenes(res: &Results) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in &res.rows {
        if !v.contains(&r.scene) {
            v.push(r.scene.clone());
        }
    }
    v
}

fn time_per_method(res: &Results, path: &Path) -> Result<(String, String)> {
    let mut methods: Vec<String> = Vec::new();
    for r in &res.rows {
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
    let rows: Vec<_> = res
        .rows
        .iter()
        .filter(|r| r.ok() && r.view == "base")
        .collect();
    let (lo, hi) = range_log(rows.iter().map(|r| r.render_median_ms));
    let n = methods.len().max(1);
    let root = SVGBackend::new(path, (1100, 120 + 28 * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    // Methods on the y axis (first at the top), time on a log x axis.
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Render time per method (base view, median, log scale)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(190)
        .build_cartesian_2d((lo..hi).log_scale(), -0.5f64..(n as f64 - 0.5))
        .map_err(err)?;
    let ms = methods.clone();
    chart
        .configure_mesh()
        .y_labels(n)
        .y_label_formatter(&|y| {
            let i = y.round();
            if (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < ms.len() {
                ms[ms.len() - 1 - i as usize].clone()
            } else {
                String::new()
            }
        })
        .y_label_style(("sans-serif", 13))
        .x_desc("render ms (log)")
        .draw()
        .map_err(err)?;
    for (si, s) in scenes(res).iter().enumerate() {
        let c = palette(si);
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| &r.scene == s)
            .filter_map(|r| {
                methods.iter().position(|m| *m == r.method).map(|i| {
                    (
                        r.render_median_ms,
                        (n - 1 - i) as f64 + (si as f64 - 1.0) * 0.12,
                    )
                })
            })
            .collect();
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled())))
            .map_err(err)?
            .label(s.clone())
            .legend(move |(x, y)| Circle::new((x, y), 5, c.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok((
        "time_per_method.svg".into(),
        "Render time of every method per scene, base view (log scale).".into(),
    ))
}

fn error_vs_time(res: &Results, path: &Path) -> Result<(String, String)> {
    let rows: Vec<_> = res
        .rows
        .iter()
        .filter(|r| r.ok() && r.method != "embree")
        .collect();
    let (lo, hi) = range_log(rows.iter().map(|r| r.render_median_ms));
    let ymax = rows
        .iter()
        .map(|r| (r.errors + r.depth_ties + r.edge_ties + 1) as f64)
        .fold(10.0, f64::max)
        * 3.0;
    let root = SVGBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Error against run time (one point per method, scene and view)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), (1f64..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("render ms (median, log)")
        .y_desc("pixels differing from Embree (errors + ties) + 1, log")
        .draw()
        .map_err(err)?;
    for (si, s) in scenes(res).iter().enumerate() {
        let c = palette(si);
        let pts: Vec<(f64, f64, String)> = rows
            .iter()
            .filter(|r| &r.scene == s)
            .map(|r| {
                (
                    r.render_median_ms,
                    (r.errors + r.depth_ties + r.edge_ties + 1) as f64,
                    r.method.clone(),
                )
            })
            .collect();
        chart
            .draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 4, c.filled())))
            .map_err(err)?
            .label(s.clone())
            .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
        chart
            .draw_series(pts.iter().filter(|p| p.1 > 1.0).map(|p| {
                Text::new(
                    p.2.clone(),
                    (p.0, p.1),
                    ("sans-serif", 10).into_font().color(&c),
                )
            }))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(("error_vs_time.svg".into(), "Pixels that differ from Embree (errors and ties, +1 so identical results sit on the bottom line) against render time; methods off the bottom line are labelled.".into()))
}

fn scaling(res: &Results, path: &Path) -> Result<(String, String)> {
    let (xlo, xhi) = range_log(res.sweep.iter().map(|p| p.triangles as f64));
    let (ylo, yhi) = range_log(res.sweep.iter().map(|p| p.render_median_ms));
    let root = SVGBackend::new(path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Render time against triangle count (built-in sphere, base view)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((xlo..xhi).log_scale(), (ylo..yhi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("triangles (log)")
        .y_desc("render ms (log)")
        .draw()
        .map_err(err)?;
    let mut methods: Vec<String> = Vec::new();
    for p in &res.sweep {
        if !methods.contains(&p.method) {
            methods.push(p.method.clone());
        }
    }
    for (mi, m) in methods.iter().enumerate() {
        let c = palette(mi);
        let pts: Vec<(f64, f64)> = res
            .sweep
            .iter()
            .filter(|p| &p.method == m)
            .map(|p| (p.triangles as f64, p.render_median_ms))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(err)?
            .label(m.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok((
        "scaling.svg".into(),
        "Render time against triangle count on the built-in sphere (10^3 upwards), base view."
            .into(),
    ))
}

fn build_vs_render(res: &Results, path: &Path) -> Result<(String, String)> {
    let rows: Vec<_> = res
        .rows
        .iter()
        .filter(|r| r.ok() && r.view == "base" && r.build_ms > 0.0 && r.family != "rasterizer")
        .collect();
    let (xlo, xhi) = range_log(rows.iter().map(|r| r.build_ms));
    let (ylo, yhi) = range_log(rows.iter().map(|r| r.render_median_ms));
    let root = SVGBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Structure build time against render time (base view)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((xlo..xhi).log_scale(), (ylo..yhi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("build ms (log)")
        .y_desc("render ms (log)")
        .draw()
        .map_err(err)?;
    for (si, s) in scenes(res).iter().enumerate() {
        let c = palette(si);
        let pts: Vec<(f64, f64, String)> = rows
            .iter()
            .filter(|r| &r.scene == s)
            .map(|r| (r.build_ms, r.render_median_ms, r.method.clone()))
            .collect();
        chart
            .draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 4, c.filled())))
            .map_err(err)?
            .label(s.clone())
            .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
        chart
            .draw_series(pts.iter().map(|p| {
                Text::new(
                    p.2.clone(),
                    (p.0, p.1),
                    ("sans-serif", 10).into_font().color(&c),
                )
            }))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(("build_vs_render.svg".into(), "Build time of each structure against its render time, per scene (CPU and GPU ray casters, Embree).".into()))
}

/// One point per ray caster and intersection variant over the stress cases: x the summed
/// stress run time, y the wrong pixels (errors against the f64 oracle plus leaks) + 1.
/// A line joins the Möller–Trumbore and `+watertight` variants of one caster, summed
/// over the same cases (those where both ran). `None` without stress rows.
fn robustness_price(res: &Results, path: &Path) -> Result<Option<(String, String)>> {
    // (base, [(ms, wrong + 1); 2])
    let pairs: Vec<(String, [(f64, f64); 2])> = crate::stress::variant_pairs(&res.stress)
        .into_iter()
        .map(|p| {
            let y = |k: usize| (p.errors[k] + p.leaks[k] + 1) as f64;
            (p.base, [(p.ms[0], y(0)), (p.ms[1], y(1))])
        })
        .collect();
    if pairs.is_empty() {
        return Ok(None);
    }
    let (lo, hi) = range_log(pairs.iter().flat_map(|p| [p.1[0].0, p.1[1].0]));
    let ymax = pairs
        .iter()
        .flat_map(|p| [p.1[0].1, p.1[1].1])
        .fold(10.0, f64::max)
        * 3.0;
    let root = SVGBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "The price of robustness: stress cases ({} per camera), Möller–Trumbore (circle) vs +watertight (triangle)",
                res.stress_size
            ),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), (1f64..ymax).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("stress run time, ms summed over the cases both variants ran (log)")
        .y_desc("wrong pixels vs the f64 oracle (errors + leaks) + 1, log")
        .draw()
        .map_err(err)?;
    for (i, (name, [mt, wt])) in pairs.iter().enumerate() {
        let c = palette(i);
        chart
            .draw_series(LineSeries::new([*mt, *wt], c.stroke_width(1)))
            .map_err(err)?;
        chart
            .draw_series([Circle::new(*mt, 5, c.filled())])
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
        chart
            .draw_series([TriangleMarker::new(*wt, 6, c.filled())])
            .map_err(err)?;
        chart
            .draw_series([Text::new(
                name.clone(),
                *mt,
                ("sans-serif", 10).into_font().color(&c),
            )])
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(Some(("robustness_price.svg".into(), "Each ray caster over the stress cases: wrong pixels (errors against the f64 oracle plus leaks, +1 so exact results sit on the bottom line) against summed run time, for Möller–Trumbore (circle) and the watertight test (triangle), joined by a line.".into())))
}

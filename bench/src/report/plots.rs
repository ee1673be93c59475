//! SVG plots (plotters): time per method, error against run time, time against triangle
//! count, build time against render time, and the price of robustness (stress-case
//! errors against run time per intersection variant). Returns (file, caption) pairs.

use super::labels::{self, PixBox};
use super::results::{Results, Row, WorkloadRow};
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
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

/// A log axis range over the positive values, widened to whole decades (so at least
/// two ticks carry a 10^k label).
fn range_log(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in vals.filter(|v| *v > 0.0 && v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    (
        10f64.powf((lo / 1.5).log10().floor()),
        10f64.powf((hi * 1.5).log10().ceil()),
    )
}

/// `k` in superscript digits ("³", "⁻²").
fn superscript(k: i32) -> String {
    const D: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if k < 0 {
        s.push('⁻');
    }
    for c in k.unsigned_abs().to_string().chars() {
        s.push(D[c.to_digit(10).unwrap() as usize]);
    }
    s
}

/// Tick label of a log axis: `10ᵏ` at exact powers of ten ("1" and "10" for 10⁰ and
/// 10¹), nothing at the ticks between (never `1000000.0`).
pub fn log_tick(v: &f64) -> String {
    if !(*v > 0.0 && v.is_finite()) {
        return String::new();
    }
    let k = v.log10().round();
    if (v / 10f64.powf(k) - 1.0).abs() > 1e-6 {
        return String::new();
    }
    match k as i32 {
        0 => "1".into(),
        1 => "10".into(),
        k => format!("10{}", superscript(k)),
    }
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot: {e:?}")
}

pub fn draw_all(res: &Results, dir: &Path) -> Result<Vec<(String, String)>> {
    register_font()?;
    let mut out = Vec::new();
    out.push(time_per_method(res, &dir.join("time_per_method.svg"))?);
    if let Some(p) = error_vs_time(res, &dir.join("error_vs_time.svg"))? {
        out.push(p);
    }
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
        .x_label_formatter(&log_tick)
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

/// One point of the error-rate plot: a method on a scene, over all its views.
#[derive(Clone, Debug)]
pub struct ErrPoint {
    pub method: String,
    pub scene: String,
    pub family: String,
    /// Mean over the views of the render median, ms.
    pub ms: f64,
    pub errors: usize,
    pub rays: usize,
}

impl ErrPoint {
    pub fn per_million(&self) -> f64 {
        self.errors as f64 * 1e6 / self.rays.max(1) as f64
    }
}

/// The points of `rows` (one workload): every `ok` row, summed over the views of each
/// scene and method, in row order. Errors against the oracle (`Row::oracle`); with
/// `oracle` false (results from before the oracle figures) against Embree.
pub fn error_points(rows: &[&Row], oracle: bool) -> Vec<ErrPoint> {
    per_scene_and_method(
        rows.iter()
            .filter(|r| r.ok() && r.render_median_ms > 0.0)
            .filter_map(|r| {
                let (errors, rays) = match (&r.oracle, oracle) {
                    (Some(o), true) => (o.errors, o.rays),
                    (None, true) => return None,
                    (_, false) => (r.errors, (r.width * r.height) as usize),
                };
                Some(ErrPoint {
                    method: r.method.clone(),
                    scene: r.scene.clone(),
                    family: r.family.clone(),
                    ms: r.render_median_ms,
                    errors,
                    rays,
                })
            }),
    )
}

/// The points of one secondary workload (`shadow`, `ao`, `diffuse`, `random`): every `ok`
/// row with figures against the oracle, summed over the views of each scene and method,
/// in row order (their trace time in `ms`).
pub fn workload_error_points(rows: &[WorkloadRow], workload: &str) -> Vec<ErrPoint> {
    per_scene_and_method(
        rows.iter()
            .filter(|r| r.workload == workload && r.ok() && r.median_ms > 0.0)
            .filter_map(|r| {
                let o = r.oracle.as_ref()?;
                Some(ErrPoint {
                    method: r.method.clone(),
                    scene: r.scene.clone(),
                    family: String::new(),
                    ms: r.median_ms,
                    errors: o.errors,
                    rays: r.rays,
                })
            }),
    )
}

/// One point per scene and method, in order of first appearance: errors and rays
/// summed over the views, time their mean.
fn per_scene_and_method(points: impl Iterator<Item = ErrPoint>) -> Vec<ErrPoint> {
    let mut out: Vec<(ErrPoint, usize)> = Vec::new();
    for q in points {
        match out
            .iter_mut()
            .find(|(p, _)| p.scene == q.scene && p.method == q.method)
        {
            Some((p, n)) => {
                p.ms += q.ms;
                p.errors += q.errors;
                p.rays += q.rays;
                *n += 1;
            }
            None => out.push((q, 1)),
        }
    }
    out.into_iter()
        .map(|(mut p, n)| {
            p.ms /= n as f64;
            p
        })
        .collect()
}

/// The secondary workloads that get a panel of their own, in this order.
const WORKLOAD_PANELS: [&str; 4] = ["shadow", "ao", "diffuse", "random"];

/// What marks a point: the reference (Embree), the f64 oracle, a `+watertight`
/// caster, a rasterizer, any other caster (Möller–Trumbore).
#[derive(Clone, Copy, PartialEq)]
enum Mark {
    Embree,
    Oracle,
    Watertight,
    Raster,
    Caster,
}

fn mark_of(p: &ErrPoint) -> Mark {
    use render::accel::intersect::Isect;
    match render::Method::parse(&p.method) {
        Ok(render::Method::Embree) => Mark::Embree,
        // the two forms of the f64 oracle
        Ok(m) if m.is_reference() => Mark::Oracle,
        Ok(m) if m.isect() == Some(Isect::Watertight) => Mark::Watertight,
        Ok(m) if m.family().is_rasterizer() => Mark::Raster,
        Ok(_) => Mark::Caster,
        // a method no longer registered (an older results file): its family column
        Err(_) if p.family == "rasterizer" => Mark::Raster,
        Err(_) => Mark::Caster,
    }
}

/// Draws one marker at pixel `p` on `area` (`c` the scene colour). Every data point
/// also gets a radius-1 dot at its exact position (the plot test counts them).
fn draw_mark(
    area: &DrawingArea<SVGBackend, Shift>,
    m: Mark,
    p: (i32, i32),
    c: RGBColor,
    dot: bool,
) -> Result<()> {
    match m {
        Mark::Embree => {
            area.draw(&Circle::new(p, 7, c.stroke_width(2)))
                .map_err(err)?;
            area.draw(&Cross::new(p, 5, BLACK.stroke_width(2)))
                .map_err(err)?;
        }
        Mark::Oracle => area
            .draw(&Circle::new(p, 5, c.stroke_width(2)))
            .map_err(err)?,
        Mark::Watertight => area
            .draw(&TriangleMarker::new(p, 6, c.filled()))
            .map_err(err)?,
        Mark::Raster => area
            .draw(&Rectangle::new(
                [(p.0 - 4, p.1 - 4), (p.0 + 4, p.1 + 4)],
                c.filled(),
            ))
            .map_err(err)?,
        Mark::Caster => area.draw(&Circle::new(p, 4, c.filled())).map_err(err)?,
    }
    if dot {
        area.draw(&Circle::new(p, 1, BLACK.filled())).map_err(err)?;
    }
    Ok(())
}

/// `error_vs_time.svg`: one panel per workload: the primary rays on top (every method),
/// then each secondary workload with figures against the oracle (the workload casters),
/// two panels a row, one legend. Results from before the oracle figures are plotted
/// against Embree, and say so. `None` without any `ok` row.
fn error_vs_time(res: &Results, path: &Path) -> Result<Option<(String, String)>> {
    let rows: Vec<&Row> = res.rows.iter().collect();
    let use_oracle = rows.iter().any(|r| r.oracle.is_some());
    let pts = error_points(&rows, use_oracle);
    if pts.is_empty() {
        return Ok(None);
    }
    let against = if use_oracle {
        "the f64 oracle"
    } else {
        "Embree (these results have no oracle figures)"
    };
    let secondary: Vec<(&str, Vec<ErrPoint>)> = WORKLOAD_PANELS
        .iter()
        .map(|&w| (w, workload_error_points(&res.workloads, w)))
        .filter(|(_, p)| !p.is_empty())
        .collect();
    let bands = secondary.len().div_ceil(2) as u32;
    let root = SVGBackend::new(path, (1500, 960 + 480 * bands)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(960);
    let (panel, legend) = top.split_horizontally(1110);
    let oracles: Vec<&str> = {
        let mut v: Vec<&str> = Vec::new();
        for r in &res.rows {
            if let Some(o) = &r.oracle {
                if !v.contains(&o.oracle.as_str()) {
                    v.push(&o.oracle);
                }
            }
        }
        v
    };
    // One numbering for every panel (the legend's), in order of first appearance, and
    // one scene colouring (the legend's).
    let mut methods: Vec<String> = Vec::new();
    let scene_list = scenes(res);
    error_rate_panel(
        &root,
        &panel,
        &pts,
        &format!(
            "Primary rays, {}x{}: errors against {against} vs render time",
            res.width, res.height
        ),
        against,
        "render ms per frame (median, mean of the views; log)",
        &scene_list,
        &mut methods,
    )?;
    if bands > 0 {
        let (grid, _) = bottom.split_horizontally(1110);
        let cells = grid.split_evenly((bands as usize, 2));
        for ((w, wpts), cell) in secondary.iter().zip(cells.iter()) {
            error_rate_panel(
                &root,
                cell,
                wpts,
                &format!("{w} rays: errors against the f64 oracle vs trace time"),
                "the f64 oracle",
                "trace ms (median of the rounds, mean of the views; log)",
                &scene_list,
                &mut methods,
            )?;
        }
    }
    error_rate_legend(&legend, &methods, &scene_list)?;
    root.present().map_err(err)?;
    let panels = if secondary.is_empty() {
        String::new()
    } else {
        format!(
            " Below, one panel per secondary workload ({}), the workload casters' errors against the f64 oracle (`cpu-cast:bvh-f64`, the same rays) against their trace time.",
            secondary
                .iter()
                .map(|(w, _)| *w)
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    Ok(Some((
        "error_vs_time.svg".into(),
        format!(
            "Errors per million rays against {against}{}, ties not counted, against render time (mean of the views' medians), one point per method and scene; exact methods sit on the line labelled 0. Each Möller–Trumbore caster is joined to its +watertight twin; Embree (circled cross) is the usual reference. Numbers name the methods (legend on the right).{panels}",
            if oracles.is_empty() {
                String::new()
            } else {
                format!(" ({})", oracles.join(", "))
            }
        ),
    )))
}

/// Draws the error-rate panel of one workload's points on `panel` (labels on `root`,
/// in pixels); `methods` holds the legend's numbering, extended with this panel's new
/// methods.
#[allow(clippy::too_many_arguments)]
fn error_rate_panel(
    root: &DrawingArea<SVGBackend, Shift>,
    panel: &DrawingArea<SVGBackend, Shift>,
    pts: &[ErrPoint],
    title: &str,
    against: &str,
    x_desc: &str,
    scene_order: &[String],
    methods: &mut Vec<String>,
) -> Result<()> {
    let (xlo, xhi) = range_log(pts.iter().map(|p| p.ms));
    // Exact points sit on a floor a decade below the smallest non-zero rate.
    let nonzero = pts.iter().map(|p| p.per_million()).filter(|&y| y > 0.0);
    let min_nz = nonzero.clone().fold(f64::INFINITY, f64::min);
    let max_nz = nonzero.fold(0.0, f64::max);
    let floor = if min_nz.is_finite() {
        10f64.powf(min_nz.log10().floor() - 1.0)
    } else {
        1.0
    };
    let top = if max_nz > 0.0 {
        10f64.powf((max_nz * 1.5).log10().ceil())
    } else {
        floor * 1e3
    }
    .max(floor * 100.0);
    let y_of = |p: &ErrPoint| p.per_million().max(floor);
    let mut chart = ChartBuilder::on(panel)
        .caption(title, ("sans-serif", 18))
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((xlo..xhi).log_scale(), (floor / 2.0..top).log_scale())
        .map_err(err)?;
    let y_tick = move |v: &f64| {
        if (v / floor - 1.0).abs() < 1e-6 {
            "0".to_string()
        } else {
            log_tick(v)
        }
    };
    chart
        .configure_mesh()
        .x_label_formatter(&log_tick)
        .y_label_formatter(&y_tick)
        .x_desc(x_desc)
        .y_desc(format!(
            "errors per million rays against {} (log; 0 on the floor)",
            against.split(" (").next().unwrap_or(against)
        ))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(DashedLineSeries::new(
            [(xlo, floor), (xhi, floor)],
            4,
            4,
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(err)?;
    // Colours by the legend's scene order (a panel may lack a scene).
    let colour = |p: &ErrPoint| {
        palette(
            scene_order
                .iter()
                .position(|s| *s == p.scene)
                .unwrap_or(scene_order.len()),
        )
    };
    // Each Möller–Trumbore caster joined to its +watertight twin (same scene).
    for p in pts.iter().filter(|p| !p.method.ends_with("+watertight")) {
        let twin = format!("{}+watertight", p.method);
        if let Some(q) = pts.iter().find(|q| q.scene == p.scene && q.method == twin) {
            chart
                .draw_series(LineSeries::new(
                    [(p.ms, y_of(p)), (q.ms, y_of(q))],
                    colour(p).stroke_width(1),
                ))
                .map_err(err)?;
        }
    }
    let px: Vec<(i32, i32)> = pts
        .iter()
        .map(|p| chart.backend_coord(&(p.ms, y_of(p))))
        .collect();
    for (p, &c) in pts.iter().zip(&px) {
        draw_mark(root, mark_of(p), c, colour(p), true)?;
    }
    // Labels: Embree by name, every other method by its number in the legend (numbers
    // shared by the panels: a method new to this one gets the next).
    for p in pts.iter().filter(|p| p.method != "embree") {
        if !methods.contains(&p.method) {
            methods.push(p.method.clone());
        }
    }
    let text: Vec<String> = pts
        .iter()
        .map(|p| match methods.iter().position(|m| *m == p.method) {
            Some(i) => (i + 1).to_string(),
            None => "Embree".into(),
        })
        .collect();
    let colours: Vec<RGBColor> = pts
        .iter()
        .map(|p| {
            if p.method == "embree" {
                BLACK
            } else {
                colour(p)
            }
        })
        .collect();
    draw_labels(
        root,
        &px,
        &text,
        &colours,
        chart.plotting_area().get_pixel_range(),
        12,
    )?;
    Ok(())
}

/// Draws `text[i]` beside pixel `px[i]` on `root` without overlaps ([`labels::place`]),
/// with a grey leader line where a label had to move away; `area` is the plot's pixel
/// range, `font` the text size.
fn draw_labels(
    root: &DrawingArea<SVGBackend, Shift>,
    px: &[(i32, i32)],
    text: &[String],
    colours: &[RGBColor],
    area: (std::ops::Range<i32>, std::ops::Range<i32>),
    font: u32,
) -> Result<()> {
    let char_w = font as f64 * 0.58;
    let sizes: Vec<(i32, i32)> = text
        .iter()
        .map(|t| {
            (
                (t.chars().count() as f64 * char_w).ceil() as i32 + 2,
                font as i32 + 1,
            )
        })
        .collect();
    let (xr, yr) = area;
    let area = PixBox {
        x0: xr.start,
        y0: yr.start,
        x1: xr.end,
        y1: yr.end,
    };
    let placed = labels::place(px, &sizes, 6, area);
    for (((&c, t), l), col) in px.iter().zip(text).zip(&placed).zip(colours) {
        if l.leader {
            root.draw(&PathElement::new(
                vec![c, l.b.nearest(c)],
                RGBColor(150, 150, 150).stroke_width(1),
            ))
            .map_err(err)?;
        }
        root.draw(&Text::new(
            t.clone(),
            (l.b.x0 + 1, l.b.y0),
            ("sans-serif", font).into_font().color(col),
        ))
        .map_err(err)?;
    }
    Ok(())
}

/// The legend of the error-rate plot: the markers, the scene colours, the numbers.
fn error_rate_legend(
    area: &DrawingArea<SVGBackend, Shift>,
    methods: &[String],
    scenes: &[String],
) -> Result<()> {
    // Coordinates relative to the legend's own area.
    let height = area.dim_in_pixel().1 as i32;
    let x = 10;
    let mut y = 30;
    let font = ("sans-serif", 12).into_font();
    let grey = RGBColor(90, 90, 90);
    for (m, what) in [
        (Mark::Embree, "Embree (the usual reference)"),
        (Mark::Oracle, "f64 oracle (brute-f64, bvh-f64)"),
        (Mark::Caster, "ray caster, Möller–Trumbore"),
        (Mark::Watertight, "ray caster, +watertight"),
        (Mark::Raster, "rasterizer"),
    ] {
        draw_mark(area, m, (x + 6, y + 6), grey, false)?;
        area.draw(&Text::new(what, (x + 20, y), font.clone()))
            .map_err(err)?;
        y += 18;
    }
    y += 6;
    for (i, s) in scenes.iter().enumerate() {
        area.draw(&Circle::new((x + 6, y + 6), 4, palette(i).filled()))
            .map_err(err)?;
        area.draw(&Text::new(s.clone(), (x + 20, y), font.clone()))
            .map_err(err)?;
        y += 16;
    }
    y += 8;
    let rows_left = ((height - y) / 15).max(1) as usize;
    let col_w = if methods.len() > rows_left { 190 } else { 380 };
    let small = ("sans-serif", 11).into_font();
    for (i, m) in methods.iter().enumerate() {
        let (cx, cy) = (
            x + (i / rows_left) as i32 * col_w,
            y + (i % rows_left) as i32 * 15,
        );
        area.draw(&Text::new(
            format!("{:>2}  {m}", i + 1),
            (cx, cy),
            small.clone(),
        ))
        .map_err(err)?;
    }
    Ok(())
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
        .x_label_formatter(&log_tick)
        .y_label_formatter(&log_tick)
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
        .x_label_formatter(&log_tick)
        .y_label_formatter(&log_tick)
        .x_desc("build ms (log)")
        .y_desc("render ms (log)")
        .draw()
        .map_err(err)?;
    let (mut px, mut text, mut colours) = (Vec::new(), Vec::new(), Vec::new());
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
        for p in &pts {
            px.push(chart.backend_coord(&(p.0, p.1)));
            text.push(p.2.clone());
            colours.push(c);
        }
    }
    draw_labels(
        &root,
        &px,
        &text,
        &colours,
        chart.plotting_area().get_pixel_range(),
        10,
    )?;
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
    let pairs: Vec<(String, [(f64, f64); 2])> = super::stress_tables::variant_pairs(&res.stress)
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
        .x_label_formatter(&log_tick)
        .y_label_formatter(&log_tick)
        .x_desc("stress run time, ms summed over the cases both variants ran (log)")
        .y_desc("wrong pixels vs the f64 oracle (errors + leaks) + 1, log")
        .draw()
        .map_err(err)?;
    let (mut px, mut text, mut colours) = (Vec::new(), Vec::new(), Vec::new());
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
        px.push(chart.backend_coord(mt));
        text.push(name.clone());
        colours.push(c);
    }
    draw_labels(
        &root,
        &px,
        &text,
        &colours,
        chart.plotting_area().get_pixel_range(),
        10,
    )?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(Some(("robustness_price.svg".into(), "Each ray caster over the stress cases: wrong pixels (errors against the f64 oracle plus leaks, +1 so exact results sit on the bottom line) against summed run time, for Möller–Trumbore (circle) and the watertight test (triangle), joined by a line.".into())))
}

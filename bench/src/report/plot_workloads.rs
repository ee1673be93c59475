//! `workloads.svg`: Mrays/s by ray workload for each caster, one panel per scene (base
//! view), so a ranking that flips between coherent and incoherent rays reads as lines
//! that cross. Called by `plots::draw_all` once the font is registered.

use super::results::Results;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

const ORDER: [&str; 5] = ["primary", "shadow", "ao", "diffuse", "random"];

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot: {e:?}")
}

/// A log-axis tick as a power of ten ("10^3"), or the plain value between powers.
/// A GPU method's line is drawn thick.
fn on_gpu(method: &str) -> bool {
    render::Method::parse(method).is_ok_and(|m| m.family().is_gpu())
}

fn tick(v: f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-6 {
        format!("10^{}", e.round() as i64)
    } else if v >= 1.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

pub fn workloads(res: &Results, path: &Path) -> Result<Option<(String, String)>> {
    let rows: Vec<_> = res
        .workloads
        .iter()
        .filter(|r| r.ok() && r.view == "base" && r.mrays_per_s > 0.0)
        .collect();
    if rows.is_empty() {
        return Ok(None);
    }
    let mut scenes: Vec<String> = Vec::new();
    let mut methods: Vec<String> = Vec::new();
    for r in &rows {
        if !scenes.contains(&r.scene) {
            scenes.push(r.scene.clone());
        }
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
    let lo = rows
        .iter()
        .map(|r| r.mrays_per_s)
        .fold(f64::INFINITY, f64::min)
        / 2.0;
    let hi = rows.iter().map(|r| r.mrays_per_s).fold(0.0, f64::max) * 2.0;
    let cols = scenes.len().min(3);
    let panel_rows = scenes.len().div_ceil(cols);
    let root = SVGBackend::new(
        path,
        (420 * cols as u32 + 220, 360 * panel_rows as u32 + 40),
    )
    .into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (plot_area, legend_area) = root.split_horizontally(420 * cols as u32);
    let panels = plot_area.split_evenly((panel_rows, cols));
    for (scene, area) in scenes.iter().zip(panels.iter()) {
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{scene} (base view)"), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.3f64..(ORDER.len() as f64 - 0.7), (lo..hi).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_labels(ORDER.len())
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < ORDER.len() {
                    ORDER[i as usize].to_string()
                } else {
                    String::new()
                }
            })
            .y_desc("Mrays/s")
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(err)?;
        for (mi, m) in methods.iter().enumerate() {
            let pts: Vec<(f64, f64)> = ORDER
                .iter()
                .enumerate()
                .filter_map(|(i, w)| {
                    rows.iter()
                        .find(|r| &r.scene == scene && &r.method == m && r.workload == *w)
                        .map(|r| (i as f64, r.mrays_per_s))
                })
                .collect();
            if pts.is_empty() {
                continue;
            }
            let color = Palette99::pick(mi).to_rgba();
            let style = if on_gpu(m) {
                color.stroke_width(2)
            } else {
                color.stroke_width(1)
            };
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(err)?;
            if m == "embree" {
                chart
                    .draw_series(pts.iter().map(|&p| Cross::new(p, 5, color.stroke_width(2))))
                    .map_err(err)?;
            } else {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(err)?;
            }
        }
    }
    // One legend for all panels: thick lines GPU, thin lines CPU, a cross for Embree.
    for (mi, m) in methods.iter().enumerate() {
        let y = 30 + 20 * mi as i32;
        let color = Palette99::pick(mi).to_rgba();
        legend_area
            .draw(&PathElement::new(
                vec![(10, y), (40, y)],
                color.stroke_width(if on_gpu(m) { 2 } else { 1 }),
            ))
            .map_err(err)?;
        legend_area
            .draw(&Text::new(m.clone(), (46, y - 7), ("sans-serif", 13)))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(Some((
        "workloads.svg".into(),
        "Mrays/s by ray workload (rays traced per second; log axis), one line per caster (thick: GPU, thin: CPU, crosses: Embree), base view of each scene: where lines cross, the ranking of the structures flips with the coherence of the rays".into(),
    )))
}

#[cfg(test)]
mod tests {
    #[test]
    fn ticks_are_powers_of_ten() {
        assert_eq!(super::tick(1000.0), "10^3");
        assert_eq!(super::tick(0.01), "10^-2");
        assert_eq!(super::tick(300.0), "300");
    }
}

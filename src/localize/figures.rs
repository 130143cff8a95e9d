//! PAPER.md Figures 4 and 5 for the localization study: rows of
//! [truth, raw, corrected] points (m).
use std::path::Path;

use plotters::prelude::*;

type Row = [[f64; 3]; 3];

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn span(rows: &[Row], k: usize) -> std::ops::Range<f64> {
    let (lo, hi) = rows.iter().flat_map(|r| r.iter().map(move |p| p[k])).fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    let pad = ((hi - lo) * 0.05).max(0.005);
    (lo - pad)..(hi + pad)
}

/// Figure 4: predicted vs true points in 3D, and the histogram of the
/// Euclidean errors, before and after correction.
pub fn figure4(rows: &[Row], path: &Path) -> Result<(), String> {
    crate::util::ensure_font()?;
    let root = BitMapBackend::new(path, (1400, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (left, right) = root.split_horizontally(720);
    let mut chart = ChartBuilder::on(&left)
        .caption("validation: truth (black), raw (red), corrected (blue), m", ("sans-serif", 20))
        .margin(20)
        .build_cartesian_3d(span(rows, 0), span(rows, 2), span(rows, 1))
        .map_err(err)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.7;
        p.pitch = 0.35;
        p.scale = 0.8;
        p.into_matrix()
    });
    chart.configure_axes().label_style(("sans-serif", 12)).draw().map_err(err)?;
    for (k, colour) in [(0usize, BLACK), (1, RED), (2, BLUE)] {
        chart.draw_series(rows.iter().map(|r| Circle::new((r[k][0], r[k][2], r[k][1]), 3, colour.filled()))).map_err(err)?;
    }
    let raw: Vec<f64> = rows.iter().map(|r| dist(&r[1], &r[0]) * 1000.0).collect();
    let cor: Vec<f64> = rows.iter().map(|r| dist(&r[2], &r[0]) * 1000.0).collect();
    let max = raw.iter().chain(&cor).copied().fold(1.0, f64::max) * 1.02;
    let bins = 30usize;
    let width = max / bins as f64;
    let count = |v: &[f64]| {
        let mut c = vec![0u32; bins];
        for x in v {
            c[((x / width) as usize).min(bins - 1)] += 1;
        }
        c
    };
    let (cr, cc) = (count(&raw), count(&cor));
    let top = cr.iter().chain(&cc).copied().max().unwrap_or(1) as f64 * 1.1;
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let mut hist = ChartBuilder::on(&right)
        .caption(format!("Euclidean error: raw RMSE {:.1} mm (red), corrected {:.1} mm (blue)", rms(&raw), rms(&cor)), ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..max, 0.0..top)
        .map_err(err)?;
    hist.configure_mesh().x_desc("error (mm)").y_desc("instances").label_style(("sans-serif", 13)).draw().map_err(err)?;
    for (c, colour) in [(&cr, RED.mix(0.5)), (&cc, BLUE.mix(0.5))] {
        hist.draw_series(
            c.iter()
                .enumerate()
                .map(|(i, n)| Rectangle::new([(i as f64 * width, 0.0), ((i + 1) as f64 * width, *n as f64)], colour.filled())),
        )
        .map_err(err)?;
    }
    root.present().map_err(err)
}

/// Figure 5: per-axis errors of every validation instance with their MAE,
/// before (red) and after (blue) correction.
pub fn figure5(rows: &[Row], path: &Path) -> Result<(), String> {
    crate::util::ensure_font()?;
    let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((3, 1));
    for (k, (area, axis)) in panels.iter().zip(["X", "Y", "Z"]).enumerate() {
        let e = |j: usize| rows.iter().map(|r| (r[j][k] - r[0][k]) * 1000.0).collect::<Vec<f64>>();
        let (raw, cor) = (e(1), e(2));
        let mae = |v: &[f64]| v.iter().map(|x| x.abs()).sum::<f64>() / v.len().max(1) as f64;
        let lim = raw.iter().chain(&cor).map(|x| x.abs()).fold(1.0, f64::max) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{axis} error (prediction - truth): raw MAE {:.2} mm (red), corrected MAE {:.2} mm (blue)", mae(&raw), mae(&cor)),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..rows.len() as f64, -lim..lim)
            .map_err(err)?;
        chart.configure_mesh().y_desc("mm").label_style(("sans-serif", 12)).draw().map_err(err)?;
        for (v, colour) in [(&raw, RED), (&cor, BLUE)] {
            chart.draw_series(LineSeries::new(v.iter().enumerate().map(|(i, x)| (i as f64, *x)), colour.stroke_width(1))).map_err(err)?;
            chart.draw_series(v.iter().enumerate().map(|(i, x)| Circle::new((i as f64, *x), 2, colour.filled()))).map_err(err)?;
        }
    }
    root.present().map_err(err)
}

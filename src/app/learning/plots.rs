//! The experiment's figure: each arm's success rate (mean over seeds, 95 %
//! interval) against env steps and against wall-clock time.
use std::path::Path;

use super::report::ExperimentReport;
use crate::app::bands::Band;

/// The two panels, drawn into the PNG at `path`.
pub(super) fn plot(r: &ExperimentReport, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    crate::util::ensure_font()?;
    let root = BitMapBackend::new(path, (1300, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let panels = root.split_evenly((1, 2));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    // Wall-clock on a log scale (learners differ by 10x and more): x is drawn at log10(s).
    let steps_x = |x: f64| x;
    let wall_x = |x: f64| x.max(1.0).log10();
    let steps_label = |v: &f64| if *v >= 1e6 { format!("{:.1}M", v / 1e6) } else { format!("{:.0}k", v / 1e3) };
    let wall_label = |v: &f64| {
        let s = 10f64.powf(*v);
        let unit = 10f64.powf(s.log10().floor() - 1.0).max(1.0); // two significant digits
        format!("{:.0}", (s / unit).round() * unit)
    };
    // (axis, caption, the x axis's description, x as drawn, its tick labels)
    type Axis<'a> = (&'a str, &'a str, &'a str, &'a dyn Fn(f64) -> f64, &'a dyn Fn(&f64) -> String);
    let axes: [Axis; 2] = [
        ("env_steps", "environment steps", "environment steps", &steps_x, &steps_label),
        (
            "wall_s",
            "wall-clock (s, log scale)",
            "wall-clock (s, log scale; a run that ended sooner holds its last value)",
            &wall_x,
            &wall_label,
        ),
    ];
    for (panel, (axis, label, desc, to_x, x_label)) in panels.iter().zip(axes) {
        let bands: Vec<&Band> = r.arms.iter().map(|a| if axis == "env_steps" { &a.by_steps } else { &a.by_wall_s }).collect();
        let max_x = bands.iter().filter_map(|b| b.x.last().copied()).fold(10.0, f64::max);
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{}: success rate against {label}", r.experiment), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(to_x(0.0)..to_x(max_x), 0.0..1.0)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(desc)
            .x_label_formatter(x_label)
            .y_desc("success rate (mean, 95 % CI)")
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (a, b)) in r.arms.iter().zip(&bands).enumerate() {
            let color = colors[k % colors.len()];
            let upper = b.x.iter().zip(&b.hi).map(|(x, y)| (to_x(*x), *y));
            let lower = b.x.iter().zip(&b.lo).rev().map(|(x, y)| (to_x(*x), *y));
            chart
                .draw_series(std::iter::once(Polygon::new(upper.chain(lower).collect::<Vec<_>>(), color.mix(0.15))))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(b.x.iter().zip(&b.mean).map(|(x, y)| (to_x(*x), *y)), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(format!("{} ({} seeds)", a.arm, a.seeds.len()))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

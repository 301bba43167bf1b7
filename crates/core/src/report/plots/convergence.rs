//! How the solvers converged: the training RMSE of every method per iteration.

use super::style::{PlotResult, colour, draw_legend, line_swatch};
use plotters::prelude::*;

/// `convergence.svg`: each method's history, both axes logarithmic (as Figure 4).
pub(super) fn convergence(
    svg: &mut String,
    curves: &[(String, Vec<f64>)],
    axis: &str,
) -> PlotResult {
    let root = SVGBackend::with_string(svg, (1000, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = curves.iter().map(|c| c.1.len()).max().unwrap_or(2).max(2);
    let positive = |v: &f64| *v > 0.0 && v.is_finite();
    let all = || {
        curves
            .iter()
            .flat_map(|c| c.1.iter())
            .filter(|v| positive(v))
    };
    let lo = all().fold(f64::MAX, |m, v| m.min(*v));
    let hi = all().fold(0.0f64, |m, v| m.max(*v));
    let (lo, hi) = if lo <= hi {
        (lo * 0.8, hi * 1.25)
    } else {
        (1e-3, 1.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption("Training RMSE per iteration", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((1usize..n).log_scale(), (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("iteration + 1")
        .y_desc(axis)
        .draw()?;
    for (i, (name, h)) in curves.iter().enumerate() {
        let c = colour(i + 1);
        let last = h.iter().rev().find(|v| positive(v)).copied().unwrap_or(0.0);
        chart
            .draw_series(LineSeries::new(
                h.iter()
                    .enumerate()
                    .filter(|(_, v)| positive(v))
                    .map(|(k, v)| (k + 1, *v)),
                c.stroke_width(2),
            ))?
            .label(format!("{name}: final {}", super::style::sig(last)))
            .legend(line_swatch(c));
    }
    draw_legend(&mut chart)?;
    root.present()?;
    Ok(())
}

//! How good: each point's error before and after (one panel per method, a log axis shared
//! by both), and the distribution of the errors (one panel per series, each binned for
//! its own range).

use super::style::{
    BEFORE, PlotResult, colour, draw_legend, grid, labelled, line_swatch, log_range, on_log,
};
use crate::report::held_out::HeldOut;
use plotters::prelude::*;

/// `residuals.svg`: per point, the nominal robot's error in grey and each method's in
/// colour, magnitudes on a log axis (the paper's Figure 5, a panel per method).
pub(super) fn per_point(svg: &mut String, held: &HeldOut, what: &str) -> PlotResult {
    let series = &held.series;
    let before = held.before();
    let methods = &series[1..];
    let (rows, cols) = grid(methods.len());
    let root = SVGBackend::with_string(svg, (1200, 60 + 300 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!("Absolute {what} per point ({}, log axis)", held.set);
    let root = root.titled(&title, ("sans-serif", 24))?;
    let n = series
        .iter()
        .map(|s| s.errors.len())
        .max()
        .unwrap_or(1)
        .max(1);
    let y = log_range(series.iter().flat_map(|s| &s.errors));
    for (k, area) in root.split_evenly((rows, cols)).iter().enumerate() {
        let Some(method) = methods.get(k) else {
            continue;
        };
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{} against before", method.name),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..n as f64, y.clone().log_scale())?;
        chart
            .configure_mesh()
            .x_desc("point")
            .y_desc("mm")
            .y_label_formatter(&|v| super::style::sig(*v))
            .draw()?;
        for (s, c) in [(before, BEFORE), (method, colour(k + 1))] {
            let at = |(i, v): (usize, &f64)| (i as f64, on_log(*v, y.start));
            chart
                .draw_series(LineSeries::new(
                    s.errors.iter().enumerate().map(at),
                    c.stroke_width(1),
                ))?
                .label(labelled(&s.name, &s.errors, "mm"))
                .legend(line_swatch(c));
            chart.draw_series(
                s.errors
                    .iter()
                    .enumerate()
                    .map(|p| Circle::new(at(p), 2, c.filled())),
            )?;
        }
        draw_legend(&mut chart)?;
    }
    root.present()?;
    Ok(())
}

/// Counts of `errors` in `bins` equal bins over `range`.
fn binned(errors: &[f64], range: (f64, f64), bins: usize) -> Vec<usize> {
    let width = (range.1 - range.0) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in errors.iter().filter(|v| v.is_finite()) {
        let b = ((v - range.0) / width).floor().max(0.0) as usize;
        counts[b.min(bins - 1)] += 1;
    }
    counts
}

/// `histogram.svg`: one panel per series, each binned over its own range, so that an
/// "after" a thousand times narrower than "before" still shows its shape.
pub(super) fn histogram(svg: &mut String, held: &HeldOut, axis: &str) -> PlotResult {
    let series = &held.series;
    let (rows, cols) = grid(series.len());
    let root = SVGBackend::with_string(svg, (1200, 60 + 280 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("Residual histograms ({}), each on its own scale", held.set),
        ("sans-serif", 24),
    )?;
    let signed = series.iter().flat_map(|s| &s.errors).any(|v| *v < 0.0);
    for (k, (area, s)) in root
        .split_evenly((rows, cols))
        .iter()
        .zip(series)
        .enumerate()
    {
        let lim = s
            .errors
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-9)
            * 1.05;
        let range = if signed { (-lim, lim) } else { (0.0, lim) };
        let bins = 24;
        let counts = binned(&s.errors, range, bins);
        let top = counts.iter().copied().max().unwrap_or(1).max(1);
        let c = if k == 0 { BEFORE } else { colour(k) };
        let mut chart = ChartBuilder::on(area)
            .caption(s.name.as_str(), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(40)
            .build_cartesian_2d(range.0..range.1, 0usize..top + top / 3 + 1)?;
        chart
            .configure_mesh()
            .x_desc(axis)
            .y_desc("points")
            .x_labels(5)
            .x_label_formatter(&|v| super::style::sig(*v))
            .draw()?;
        let width = (range.1 - range.0) / bins as f64;
        chart
            .draw_series(counts.iter().enumerate().map(|(b, &n)| {
                let x0 = range.0 + b as f64 * width;
                Rectangle::new([(x0, 0), (x0 + width, n)], c.mix(0.7).filled())
            }))?
            .label(labelled(&s.name, &s.errors, "mm"))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.filled()));
        draw_legend(&mut chart)?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_error_lands_in_a_bin_including_the_edges() {
        let counts = binned(&[-1.0, 0.0, 0.999, 1.0, f64::NAN], (-1.0, 1.0), 4);
        assert_eq!(counts, vec![1, 0, 1, 2]);
    }
}

//! SVG plots of a calibration (the analogues of the paper's Figures 3–5): per-point cable
//! error before and after, residual histograms, and the training curve of every method.

use crate::calib::metrics::point_errors;
use crate::calib::pipeline::Calibration;
use plotters::prelude::*;
use std::path::PathBuf;

const COLOURS: [RGBColor; 13] = [
    RGBColor(90, 90, 90),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 128),
    RGBColor(128, 0, 0),
    RGBColor(0, 128, 96),
];

type PlotResult = Result<(), Box<dyn std::error::Error>>;

fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

/// A plot that could not be drawn: the file it is for, and why.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct PlotError {
    pub path: PathBuf,
    pub message: String,
}

/// Renders `residuals.svg`, `histogram.svg` and `convergence.svg` (all methods, as Figure
/// 4) from the first fold: each file's name and its SVG text (the caller writes them).
pub fn render_report(cal: &Calibration) -> Result<Vec<(&'static str, String)>, PlotError> {
    let fold = &cal.folds[0];
    let use_test = !fold.test.is_empty();
    let set = if use_test { "test" } else { "train" };
    let before = if use_test {
        &fold.before_test_residuals
    } else {
        &fold.before_train_residuals
    };
    // One error per point: the cable-length residual, or a tracker's position distance.
    let m = cal.layout.measurement;
    let mut series: Vec<(String, Vec<f64>)> = vec![("before".to_string(), point_errors(m, before))];
    for run in &fold.runs {
        let r = if use_test {
            &run.test_residuals
        } else {
            &run.train_residuals
        };
        series.push((run.method.name().to_string(), point_errors(m, r)));
    }
    // A solver's history is the RMS of the rows it fits: for a tracker, weighted rows
    // (position, and for a pose orientation in millimetre equivalents), not the 3-D error.
    let what = if m.is_tracker() {
        (
            "3-D position error",
            "position error (mm)",
            "train RMS of the weighted rows (mm)",
        )
    } else {
        (
            "cable-length error",
            "model - measured (mm)",
            "train RMSE (mm)",
        )
    };
    let files = ["residuals.svg", "histogram.svg", "convergence.svg"];
    let curves: Vec<(String, Vec<f64>)> = fold
        .runs
        .iter()
        .map(|r| (r.method.name().to_string(), r.history.clone()))
        .collect();
    let err = |f: &str, e: Box<dyn std::error::Error>| PlotError {
        path: PathBuf::from(f),
        message: e.to_string(),
    };
    let mut svgs = [String::new(), String::new(), String::new()];
    per_point(&mut svgs[0], &series, set, what.0).map_err(|e| err(files[0], e))?;
    histogram(&mut svgs[1], &series, set, what.1).map_err(|e| err(files[1], e))?;
    convergence(&mut svgs[2], &curves, what.2).map_err(|e| err(files[2], e))?;
    Ok(files.into_iter().zip(svgs).collect())
}

/// One panel per method: its absolute error per point over the "before" error in grey
/// (the paper's Figure 5, with a panel each so that twelve methods stay readable).
fn per_point(svg: &mut String, series: &[(String, Vec<f64>)], set: &str, what: &str) -> PlotResult {
    let panels = series.len().saturating_sub(1).max(1);
    let cols = panels.min(3);
    let rows = panels.div_ceil(cols);
    let root = SVGBackend::with_string(svg, (1200, 60 + 260 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("Absolute {what} per {set} point"),
        ("sans-serif", 24),
    )?;
    let n = series.iter().map(|s| s.1.len()).max().unwrap_or(1).max(1);
    let ymax = series
        .iter()
        .flat_map(|s| s.1.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-9)
        * 1.1;
    let before = &series[0].1;
    for (k, area) in root.split_evenly((rows, cols)).iter().enumerate() {
        let Some((name, r)) = series.get(k + 1) else {
            continue;
        };
        let c = colour(k + 1);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{name} vs before"), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(48)
            .build_cartesian_2d(0f64..n as f64, 0f64..ymax)?;
        chart
            .configure_mesh()
            .x_desc("point")
            .y_desc("mm")
            .light_line_style(WHITE)
            .draw()?;
        chart.draw_series(LineSeries::new(
            before.iter().enumerate().map(|(i, v)| (i as f64, v.abs())),
            RGBColor(170, 170, 170).stroke_width(1),
        ))?;
        chart.draw_series(LineSeries::new(
            r.iter().enumerate().map(|(i, v)| (i as f64, v.abs())),
            c.stroke_width(2),
        ))?;
        chart.draw_series(
            r.iter()
                .enumerate()
                .map(|(i, v)| Circle::new((i as f64, v.abs()), 2, c.filled())),
        )?;
    }
    root.present()?;
    Ok(())
}

fn histogram(svg: &mut String, series: &[(String, Vec<f64>)], set: &str, axis: &str) -> PlotResult {
    let root = SVGBackend::with_string(svg, (1000, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let lim = series
        .iter()
        .flat_map(|s| s.1.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-9)
        * 1.05;
    let bins = 30usize;
    let width = 2.0 * lim / bins as f64;
    let counts: Vec<Vec<usize>> = series
        .iter()
        .map(|(_, r)| {
            let mut c = vec![0usize; bins];
            for v in r {
                let b = (((v + lim) / width).floor() as usize).min(bins - 1);
                c[b] += 1;
            }
            c
        })
        .collect();
    let cmax = counts.iter().flatten().copied().max().unwrap_or(1).max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Residual histogram ({set} set)"),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-lim..lim, 0usize..cmax + 1)?;
    chart
        .configure_mesh()
        .x_desc(axis)
        .y_desc("points")
        .draw()?;
    for (i, ((name, _), c)) in series.iter().zip(&counts).enumerate() {
        let col = colour(i);
        chart
            .draw_series(c.iter().enumerate().map(|(b, &k)| {
                let x0 = -lim + b as f64 * width;
                Rectangle::new([(x0, 0), (x0 + width, k)], col.mix(0.35).filled())
            }))?
            .label(name.as_str())
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 15, y + 5)], col.mix(0.6).filled())
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

fn convergence(svg: &mut String, curves: &[(String, Vec<f64>)], axis: &str) -> PlotResult {
    let root = SVGBackend::with_string(svg, (1000, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = curves.iter().map(|c| c.1.len()).max().unwrap_or(2).max(2);
    let positive = |v: &f64| *v > 0.0 && v.is_finite();
    let lo = curves
        .iter()
        .flat_map(|c| c.1.iter())
        .filter(|v| positive(v))
        .fold(f64::MAX, |m, v| m.min(*v));
    let hi = curves
        .iter()
        .flat_map(|c| c.1.iter())
        .filter(|v| positive(v))
        .fold(0.0f64, |m, v| m.max(*v));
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
        .build_cartesian_2d((1usize..n).log_scale(), lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("iteration + 1")
        .y_desc(axis)
        .draw()?;
    for (i, (name, h)) in curves.iter().enumerate() {
        let c = colour(i + 1);
        chart
            .draw_series(LineSeries::new(
                h.iter()
                    .enumerate()
                    .filter(|(_, v)| positive(v))
                    .map(|(k, v)| (k + 1, *v)),
                c.stroke_width(2),
            ))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

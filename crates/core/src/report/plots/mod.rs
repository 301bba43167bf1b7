//! SVG plots of a calibration, written by `calibrate --report DIR`:
//!
//! - how good: `residuals.svg` (each point's error before and after, a panel per method,
//!   log axis) and `histogram.svg` (a panel per series, each on its own scale), RMSE and
//!   MAX in every legend;
//! - where the remaining error sits: `joints.svg` (against each joint), `groups.svg` (per
//!   pose group) and, for a tracker, `positions.svg` (the 3-D error at each measured
//!   position);
//! - which parameters moved: `parameters.svg` (deviations from nominal with ±σ);
//! - how the solvers converged: `convergence.svg` (the paper's Figure 4).
//!
//! All but the convergence pool the held-out points of every fold (the training points
//! when nothing was held out); the "where" plots show the first method, the result's.

mod convergence;
mod errors;
mod parameters;
mod places;
mod style;

use super::held_out::held_out;
use crate::calib::params::{Measurement, ReadingKind};
use crate::calib::pipeline::Calibration;
use cablecal_model::point::Dataset;
use std::path::PathBuf;

/// A plot that could not be drawn: the file it is for, and why.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct PlotError {
    pub path: PathBuf,
    pub message: String,
}

/// A plot's drawing into its SVG text.
type Draw<'a> = Box<dyn Fn(&mut String) -> style::PlotResult + 'a>;

/// Every plot of `cal` over the points of `data` (its inputs): each file's name and SVG
/// text (the caller writes them).
pub fn render_report(
    cal: &Calibration,
    data: &Dataset,
) -> Result<Vec<(&'static str, String)>, PlotError> {
    let m = cal.layout.measurement();
    let held = held_out(cal);
    let (what, axis, history) = labels(m);
    let curves: Vec<(String, Vec<f64>)> = cal.folds[0]
        .runs
        .iter()
        .map(|r| (r.method.name().to_string(), r.history.clone()))
        .collect();
    let run0 = &cal.folds[0].runs[0];
    let moved = crate::report::deviation::run_deviations(&cal.layout, &cal.nominal, run0);
    let mut plots: Vec<(&'static str, Draw)> = vec![
        (
            "residuals.svg",
            Box::new(|s| errors::per_point(s, &held, what)),
        ),
        (
            "histogram.svg",
            Box::new(|s| errors::histogram(s, &held, axis)),
        ),
        ("joints.svg", Box::new(|s| places::joints(s, &held, data))),
        ("groups.svg", Box::new(|s| places::groups(s, &held, data))),
        (
            "parameters.svg",
            Box::new(|s| parameters::parameters(s, &held.first().name, &moved)),
        ),
        (
            "convergence.svg",
            Box::new(|s| convergence::convergence(s, &curves, history)),
        ),
    ];
    if m.reads_position() {
        plots.push((
            "positions.svg",
            Box::new(|s| places::positions(s, &held, data)),
        ));
    }
    draw_all(plots)
}

/// What the plots of measurement `m` call its error, their error axis and the solvers'
/// history. A solver's history is the RMS of the rows it fits: for a tracker, weighted
/// rows (position, and for a pose orientation in millimetre equivalents), not the 3-D error.
fn labels(m: Measurement) -> (&'static str, &'static str, &'static str) {
    match m.reading() {
        ReadingKind::Position | ReadingKind::PositionAndTurn => (
            "3-D position error",
            "position error (mm)",
            "train RMS of the weighted rows (mm)",
        ),
        ReadingKind::Length => (
            "cable-length error",
            "model − measured (mm)",
            "train RMSE (mm)",
        ),
    }
}

/// Each plot drawn into its SVG text, named.
fn draw_all(
    plots: Vec<(&'static str, Draw<'_>)>,
) -> Result<Vec<(&'static str, String)>, PlotError> {
    plots
        .into_iter()
        .map(|(name, draw)| {
            let mut svg = String::new();
            draw(&mut svg).map_err(|e| PlotError {
                path: PathBuf::from(name),
                message: e.to_string(),
            })?;
            Ok((name, svg))
        })
        .collect()
}

//! Validation on a separate recording: the calibrated robot is held, and only what
//! belongs to the recording's setup is refitted on it — the cable anchor (the sensor may
//! have been moved) and the zero of every session the calibration did not see. The rest of
//! the residual is the robot's error at those poses.

use super::metrics::Metrics;
use super::residual::CableModel;
use super::selection::data_identifiable;
use super::solve::lm::{LmOptions, levenberg_marquardt};
use super::solve::solver_scale;

/// One estimate on the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationFit {
    pub metrics: Metrics,
    pub residuals: Vec<f64>,
    /// The refitted anchor, mm.
    pub anchor_mm: [f64; 3],
}

/// The validation of one method: the nominal robot ("before") and the calibrated one.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    pub points: usize,
    pub before: ValidationFit,
    pub after: ValidationFit,
}

/// Fits the setup of `model`'s points (the `anchor` parameters and the offsets of sessions
/// that `trained` does not mark) with everything else of `x` held, and measures it.
pub fn evaluate(
    model: &CableModel<'_>,
    x: &[f64],
    anchor: &[usize],
    trained: &[bool],
    lm: &LmOptions,
) -> ValidationFit {
    let layout = model.layout;
    let mut cols = anchor.to_vec();
    for s in 0..layout.sessions {
        let present = model.points.iter().any(|p| p.session == s);
        if present && !trained.get(s).copied().unwrap_or(false) {
            cols.push(layout.offset_index(s));
        }
    }
    let cols = data_identifiable(model, x, &cols);
    let scale = solver_scale(layout, &cols);
    let fit = levenberg_marquardt(model, x, &cols, &scale, lm, None);
    let residuals = model.residual_vec(&fit.x);
    let a = layout.anchor(&fit.x);
    ValidationFit {
        metrics: Metrics::of(&residuals).unwrap_or_default(),
        residuals,
        anchor_mm: [a.x, a.y, a.z],
    }
}

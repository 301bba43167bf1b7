//! Validation on a separate recording: the calibrated robot is held, and only what
//! belongs to the recording's setup and was not trained is refitted on it — the cable
//! anchor of a recording the calibration did not see (the sensor may have been moved)
//! and the zero of every session it did not see, or for a tracker the transform of every setup the calibration did not
//! see. The rest of the residual is the robot's error at those poses.

use super::fitting::{unseen_anchor_cols, unseen_setup_cols};
use super::metrics::Metrics;
use super::params::Placement;
use super::residual::MeasurementModel;
use super::selection::data_identifiable;
use super::solve::lm::{LmOptions, levenberg_marquardt};

/// One estimate on the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationFit {
    /// Cable-length metrics, or a tracker's position metrics (mm).
    pub metrics: Metrics,
    /// Orientation metrics of a pose calibration (degrees).
    pub orientation: Option<Metrics>,
    pub residuals: Vec<f64>,
    /// The names of the parameters refitted on the recording.
    pub refitted: Vec<String>,
    /// The anchor of the recording (refitted unless the inputs had it), mm.
    pub anchor_mm: [f64; 3],
}

/// The validation of one method: the nominal robot ("before") and the calibrated one.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    pub points: usize,
    pub before: ValidationFit,
    pub after: ValidationFit,
}

/// What is refitted on a recording: what it does not share with the calibration's inputs.
/// For a cable the anchor of every recording none of whose sessions `trained` marks (the
/// sensor may have been moved) and the offsets of the sessions it does not mark; for a tracker the transform of every setup present that
/// `trained` does not mark (a placement the inputs had, named by the mapping's session
/// column, keeps its trained transform).
pub fn setup_cols(model: &MeasurementModel<'_>, trained: &[bool]) -> Vec<usize> {
    let layout = model.layout;
    let present = |s: usize| model.points.iter().any(|p| p.session == s);
    if layout.measurement().placement() == Placement::Setup {
        return unseen_setup_cols(model, trained);
    }
    let mut cols = unseen_anchor_cols(model, trained);
    for s in 0..layout.sessions() {
        let Some(col) = layout.fitted_offset(s) else {
            continue;
        };
        if present(s) && !trained.get(s).copied().unwrap_or(false) && !cols.contains(&col) {
            cols.push(col);
        }
    }
    cols
}

/// Fits `cols` (see [`setup_cols`]) on `model`'s points with everything else of `x` held,
/// and measures the result (for a tracker: positions, and orientations of a pose).
pub fn evaluate(
    model: &MeasurementModel<'_>,
    x: &[f64],
    cols: &[usize],
    lm: &LmOptions,
) -> ValidationFit {
    let layout = model.layout;
    let cols = data_identifiable(model, x, cols);
    let scale = layout.solver_scale(&cols);
    let fit = levenberg_marquardt(model, x, &cols, &scale, lm, None);
    let mut residuals = model.residual_vec(&fit.x);
    model.unweighted(&mut residuals);
    let recording = model
        .points
        .first()
        .map_or(0, |p| layout.anchor_of(p.session));
    let a = layout.anchor_at(&fit.x, recording);
    ValidationFit {
        refitted: cols
            .iter()
            .map(|&j| layout.params()[j].name.clone())
            .collect(),
        metrics: Metrics::of_rows(layout.measurement(), &residuals).unwrap_or_default(),
        orientation: Metrics::orientation_of_rows(layout.measurement(), &residuals),
        residuals,
        anchor_mm: [a.x, a.y, a.z],
    }
}

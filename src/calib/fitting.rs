//! The fitting steps every part of a calibration shares: building the model of a set of
//! points, the "before" fit (nominal robot, only the cell's anchor and offsets fitted), the
//! LM fit under a prior, and residuals at held-out points.

use super::kinematics::Link;
use super::params::Layout;
use super::prior::{PriorSettings, lm_with_prior};
use super::residual::CableModel;
use super::selection::data_identifiable;
use super::solve::lm::{LmOptions, levenberg_marquardt};
use super::solve::{Fit, solver_scale};
use crate::input::Point;

/// How the model of a set of points is built: the layout, the nominal links and whether
/// positions are xyz-anchored.
#[derive(Debug, Clone, Copy)]
pub struct ModelSpec<'a> {
    pub layout: &'a Layout,
    pub links: &'a [Link],
    pub anchor_xyz: bool,
}

impl<'a> ModelSpec<'a> {
    /// The model of `points`.
    pub fn build(&self, points: &'a [Point]) -> CableModel<'a> {
        if self.anchor_xyz {
            CableModel::anchored(self.layout, points, self.links)
        } else {
            CableModel::new(self.layout, points)
        }
    }
}

/// The nominal robot with only `setup` (the anchor and the offsets, as far as these points
/// can identify them) fitted, from `x_nom`.
pub fn before_fit(
    model: &CableModel<'_>,
    x_nom: &[f64],
    setup: &[usize],
    opts: &LmOptions,
) -> Vec<f64> {
    let cols = data_identifiable(model, x_nom, setup);
    let scale = solver_scale(model.layout, &cols);
    levenberg_marquardt(model, x_nom, &cols, &scale, opts, None).x
}

/// LM over `cols` from `x0`, under `prior` toward `nominal` (or plain least squares).
pub fn lm_fit(
    model: &CableModel<'_>,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
    prior: Option<PriorSettings>,
    opts: &LmOptions,
) -> Fit {
    let scale = solver_scale(model.layout, cols);
    match prior {
        None => levenberg_marquardt(model, x0, cols, &scale, opts, None),
        Some(p) => lm_with_prior(model, nominal, x0, cols, &scale, opts, p),
    }
}

/// `x` with the cable offset of every session of `model` that `seen` does not mark
/// refitted to `model`'s points (the mean residual removed): a session with no training
/// points has no fitted zero, and a held-out point must not be charged for that.
pub fn with_unseen_offsets(model: &CableModel<'_>, x: &[f64], seen: &[bool]) -> Vec<f64> {
    let layout = model.layout;
    let r = model.residual_vec(x);
    let mut sums = vec![(0.0, 0usize); layout.sessions];
    for (p, v) in model.points.iter().zip(&r) {
        if !seen.get(p.session).copied().unwrap_or(false) {
            sums[p.session].0 += v;
            sums[p.session].1 += 1;
        }
    }
    let mut out = x.to_vec();
    for (s, &(sum, n)) in sums.iter().enumerate() {
        if n > 0 {
            out[layout.offset_index(s)] -= sum / n as f64;
        }
    }
    out
}

/// Which sessions have points in `points`.
pub fn sessions_seen(points: &[Point], sessions: usize) -> Vec<bool> {
    let mut seen = vec![false; sessions];
    for p in points {
        seen[p.session] = true;
    }
    seen
}

/// Residuals at held-out points of the estimate `x` fitted to points from the sessions
/// `seen`.
pub fn held_out_residuals(model: &CableModel<'_>, x: &[f64], seen: &[bool]) -> Vec<f64> {
    if model.points.iter().all(|p| seen[p.session]) {
        return model.residual_vec(x);
    }
    model.residual_vec(&with_unseen_offsets(model, x, seen))
}

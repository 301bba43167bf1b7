//! The fitting steps every part of a calibration shares: building the model of a set of
//! points, the "before" fit (nominal robot, only the cell's anchor and offsets fitted), the
//! LM fit under a prior, and residuals at held-out points.

use super::params::{Layout, Placement, Zero};
use super::prior::{PriorSettings, lm_with_prior};
use super::residual::MeasurementModel;
use super::selection::data_identifiable;
use super::solve::Fit;
use super::solve::lm::{LmOptions, levenberg_marquardt};
use cablecal_model::kinematics::Link;
use cablecal_model::point::Point;

/// How the model of a set of points is built: the layout, and whether positions are
/// xyz-anchored to the flange of the controller's links (which computed the x, y, z).
#[derive(Debug, Clone, Copy)]
pub struct ModelSpec<'a> {
    pub layout: &'a Layout,
    pub controller: &'a [Link],
    pub anchor_xyz: bool,
}

impl<'a> ModelSpec<'a> {
    /// The model of `points`.
    pub fn build(&self, points: &'a [Point]) -> MeasurementModel<'a> {
        if self.anchor_xyz {
            MeasurementModel::anchored(self.layout, points, self.controller)
        } else {
            MeasurementModel::new(self.layout, points)
        }
    }
}

/// The nominal robot with only `setup` (the anchor and the offsets, as far as these points
/// can identify them) fitted, from `x_nom`.
pub fn before_fit(
    model: &MeasurementModel<'_>,
    x_nom: &[f64],
    setup: &[usize],
    opts: &LmOptions,
) -> Vec<f64> {
    let cols = data_identifiable(model, x_nom, setup);
    let scale = model.layout.solver_scale(&cols);
    levenberg_marquardt(model, x_nom, &cols, &scale, opts, None).x
}

/// LM over `cols` from `x0`, under `prior` toward `nominal` (or plain least squares).
pub fn lm_fit(
    model: &MeasurementModel<'_>,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
    prior: Option<PriorSettings>,
    opts: &LmOptions,
) -> Fit {
    let scale = model.layout.solver_scale(cols);
    match prior {
        None => levenberg_marquardt(model, x0, cols, &scale, opts, None),
        Some(p) => lm_with_prior(model, nominal, x0, cols, &scale, opts, p),
    }
}

/// Removes from `residuals` (one per point of `points`) the mean residual of every
/// session that `seen` does not mark: a session with no training points has no fitted
/// cable zero, so its zero is taken from its own points (the offset enters additively, so
/// this equals refitting that session's offset) and a held-out point is not charged for it.
pub fn remove_unseen_zeros(points: &[Point], residuals: &mut [f64], seen: &[bool]) {
    debug_assert_eq!(
        points.len(),
        residuals.len(),
        "one cable residual per point"
    );
    let sessions = points.iter().map(|p| p.session + 1).max().unwrap_or(0);
    let mut sums = vec![(0.0, 0usize); sessions];
    for (p, v) in points.iter().zip(residuals.iter()) {
        if !seen.get(p.session).copied().unwrap_or(false) {
            sums[p.session].0 += v;
            sums[p.session].1 += 1;
        }
    }
    for (p, v) in points.iter().zip(residuals.iter_mut()) {
        let (sum, n) = sums[p.session];
        if n > 0 {
            *v -= sum / n as f64;
        }
    }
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
/// `seen`: a cable session no training point saw loses its mean (see
/// [`remove_unseen_zeros`]); a tracker setup no training point saw has its transform
/// refitted on its own points (see [`refit_unseen_setups`]). Tracker rows come back
/// unweighted (mm and radians).
pub fn held_out_residuals(model: &MeasurementModel<'_>, x: &[f64], seen: &[bool]) -> Vec<f64> {
    held_out_rows(model, x, seen, |x| model.residual_vec(x))
}

/// As [`held_out_residuals`], with the rows at a parameter vector given by `rows` (a
/// method's own prediction, such as the RBF's learned correction on top of the model).
pub fn held_out_rows(
    model: &MeasurementModel<'_>,
    x: &[f64],
    seen: &[bool],
    rows: impl Fn(&[f64]) -> Vec<f64>,
) -> Vec<f64> {
    if model.measurement().placement() == Placement::Setup {
        let x = refit_unseen_setups(model, x, seen);
        let mut r = rows(&x);
        model.unweighted(&mut r);
        return r;
    }
    let x = refit_unseen_anchors(model, x, seen);
    let mut r = rows(&x);
    if model.measurement().zero() == Zero::Fitted {
        remove_unseen_zeros(model.points, &mut r, seen);
    }
    r
}

/// The anchor (and the zeros of its sessions) of every cable recording among `model`'s
/// points of which `seen` marks no session: what a recording no calibration point saw
/// refits before the calibrated arm is judged in it (as [`refit_unseen_setups`] does for a
/// tracker placement).
pub fn unseen_anchor_cols(model: &MeasurementModel<'_>, seen: &[bool]) -> Vec<usize> {
    let layout = model.layout;
    let seen_of = |s: usize| seen.get(s).copied().unwrap_or(false);
    let trained: Vec<usize> = (0..layout.sessions())
        .filter(|&s| seen_of(s))
        .map(|s| layout.anchor_of(s))
        .collect();
    let mut sessions: Vec<usize> = model.points.iter().map(|p| p.session).collect();
    sessions.sort_unstable();
    sessions.dedup();
    let unseen: Vec<usize> = sessions
        .into_iter()
        .filter(|&s| !trained.contains(&layout.anchor_of(s)))
        .collect();
    let mut cols: Vec<usize> = Vec::new();
    for &s in &unseen {
        let a0 = layout.session_anchor_index(s);
        for k in 0..3 {
            if !cols.contains(&(a0 + k)) {
                cols.push(a0 + k);
            }
        }
        if let Some(col) = layout.fitted_offset(s).filter(|_| !seen_of(s)) {
            cols.push(col);
        }
    }
    cols
}

/// `x` with [`unseen_anchor_cols`] fitted to `model`'s points, everything else held.
fn refit_unseen_anchors(model: &MeasurementModel<'_>, x: &[f64], seen: &[bool]) -> Vec<f64> {
    refit_only(model, x, &unseen_anchor_cols(model, seen))
}

/// `x` with `cols` (as far as `model`'s points identify them) fitted to `model`'s points by
/// LM, everything else held; `x` itself when `cols` is empty.
fn refit_only(model: &MeasurementModel<'_>, x: &[f64], cols: &[usize]) -> Vec<f64> {
    if cols.is_empty() {
        return x.to_vec();
    }
    let cols = data_identifiable(model, x, cols);
    let scale = model.layout.solver_scale(&cols);
    levenberg_marquardt(model, x, &cols, &scale, &LmOptions::default(), None).x
}

/// The transform parameters of every tracker setup among `model`'s points that `seen`
/// does not mark.
pub fn unseen_setup_cols(model: &MeasurementModel<'_>, seen: &[bool]) -> Vec<usize> {
    let layout = model.layout;
    let mut present = vec![false; layout.sessions()];
    for p in model.points {
        present[p.session] = true;
    }
    (0..layout.sessions())
        .filter(|&s| present[s] && !seen.get(s).copied().unwrap_or(false))
        .flat_map(|s| (0..6).map(move |k| layout.setup_index(s, k)))
        .collect()
}

/// `x` with the transform of every tracker setup that `seen` does not mark fitted to
/// `model`'s points, everything else held: how a tracker placement that no calibration
/// point saw is located before the calibrated arm is judged in it.
pub fn refit_unseen_setups(model: &MeasurementModel<'_>, x: &[f64], seen: &[bool]) -> Vec<f64> {
    refit_only(model, x, &unseen_setup_cols(model, seen))
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::point::Reading;

    fn point(session: usize) -> Point {
        Point {
            q: vec![0.0; 6],
            reading: Reading::Length(0.0),
            session,
            xyz: None,
            group: 0,
        }
    }

    #[test]
    fn only_sessions_without_training_points_lose_their_mean() {
        let points = [point(0), point(1), point(1), point(0)];
        let mut r = [1.0, 5.0, 7.0, -1.0];
        remove_unseen_zeros(&points, &mut r, &[true, false]);
        assert_eq!(r, [1.0, -1.0, 1.0, -1.0]);
        let mut all_seen = [1.0, 5.0, 7.0, -1.0];
        remove_unseen_zeros(&points, &mut all_seen, &[true, true]);
        assert_eq!(all_seen, [1.0, 5.0, 7.0, -1.0]);
    }
}

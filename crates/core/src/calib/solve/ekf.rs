//! The paper's extended Kalman filter (equations 7–11).
//!
//! The parameters are a static state (`eta_k|k-1 = eta_k-1|k-1`); each training point is one
//! predict/update step with the cable length as the measurement; a pass over all points is
//! one iteration, and every pass starts again from the initial covariance (Algorithm 1,
//! lines 4–6), visiting the points in a seeded random order. For the cable the state is
//! kept in SI units (metres, radians), the units of the authors' published code; their
//! defaults of P, Q and R (1e-6 I, 1e-6 I and 1e-4 I: 1 mm or 1 mrad per parameter and a
//! 10 mm measurement sigma) are this type's defaults. The calibration's EKF (see
//! `MethodSettings`) starts instead from the prior's variances, with Q = 0 and the start's
//! residual variance as R.

use super::Fit;
use super::problem::{ModelSequence, Sequential};
use crate::calib::residual::MeasurementModel;
use cablecal_model::rng::Rng;
use nalgebra::{DMatrix, DVector};

/// Settings of the EKF (and of the UKF, which shares them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfOptions {
    /// Initial error covariance, times I (SI units).
    pub p0: f64,
    /// Process noise per step, times I.
    pub q: f64,
    /// Measurement noise variance (m^2).
    pub r: f64,
    /// Replace `r` by the residual variance at the start (the calibration's EKF: its
    /// measurement noise is what the "before" fit leaves unexplained).
    pub r_from_start: bool,
    /// Passes over the training points (the paper's I1).
    pub passes: usize,
    /// Visit the points in a fresh seeded order each pass. A filter with process noise
    /// weighs its last measurements most, and calibration logs come in clusters of similar
    /// poses, so file order would bias the estimate toward the last cluster.
    pub shuffle: bool,
    pub seed: u64,
}

impl Default for EkfOptions {
    fn default() -> Self {
        EkfOptions {
            p0: 1e-6,
            q: 1e-6,
            r: 1e-4,
            r_from_start: false,
            passes: 20,
            shuffle: true,
            seed: 1,
        }
    }
}

/// The measurement order of each pass.
pub(crate) struct PassOrder {
    rng: Rng,
    order: Vec<usize>,
    shuffle: bool,
}

impl PassOrder {
    pub(crate) fn new(n: usize, shuffle: bool, seed: u64) -> Self {
        PassOrder {
            rng: Rng::new(seed),
            order: (0..n).collect(),
            shuffle,
        }
    }

    pub(crate) fn next_pass(&mut self) -> &[usize] {
        if self.shuffle {
            self.rng.shuffle(&mut self.order);
        }
        &self.order
    }
}

/// Runs the EKF on sequential measurements from `z = 0`, every pass starting from the
/// diagonal covariance `p0` (one variance per state, SI units); returns the state and the
/// RMSE history (start, then after each pass).
pub fn ekf_sequential(
    problem: &impl Sequential,
    opts: &EkfOptions,
    p0: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let k = problem.dim();
    assert_eq!(p0.len(), k, "one initial variance per state");
    let mut z = vec![0.0; k];
    let mut history = vec![problem.report_rmse(&z)];
    let mut grad = vec![0.0; k];
    let mut order = PassOrder::new(problem.len(), opts.shuffle, opts.seed);
    for _ in 0..opts.passes {
        // Algorithm 1, line 5: every pass starts from the initial covariance.
        let mut p = DMatrix::from_diagonal(&DVector::from_column_slice(p0));
        for &i in order.next_pass() {
            // Prediction (equations 7-8): the state is static, the covariance grows by Q.
            for d in 0..k {
                p[(d, d)] += opts.q;
            }
            let residual = problem.residual_gradient(&z, i, &mut grad);
            let h = DVector::from_column_slice(&grad);
            // Gain and update (equations 9-11). With a scalar measurement,
            // (I - K H) P = P - (P H^T)(P H^T)^T / s, which stays symmetric.
            let ph = &p * &h;
            let s = h.dot(&ph) + opts.r;
            for (zd, g) in z.iter_mut().zip(ph.iter()) {
                *zd -= g / s * residual;
            }
            p.ger(-1.0 / s, &ph, &ph, 1.0);
        }
        history.push(problem.report_rmse(&z));
    }
    (z, history)
}

/// Runs `filter` (a Kalman-type filter over sequential measurements: the EKF or the UKF)
/// from `x0` over the free parameters `cols` of the cable model, in SI units.
pub fn filter_fit(
    filter: impl Fn(&ModelSequence<'_>, &EkfOptions) -> (Vec<f64>, Vec<f64>),
    model: &MeasurementModel<'_>,
    x0: &[f64],
    cols: &[usize],
    opts: &EkfOptions,
) -> Fit {
    let seq = ModelSequence::new(model, x0, cols);
    let (z, history) = filter(&seq, opts);
    Fit {
        x: seq.params(&z),
        iterations: opts.passes,
        history,
        correction: None,
        prior: None,
    }
}

/// Runs the EKF from `x0` over the free parameters `cols` of the cable model, every pass
/// starting from the initial variances `p0` (SI units, one per column).
pub fn ekf(
    model: &MeasurementModel<'_>,
    x0: &[f64],
    cols: &[usize],
    opts: &EkfOptions,
    p0: &[f64],
) -> Fit {
    filter_fit(|s, o| ekf_sequential(s, o, p0), model, x0, cols, opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::solve::problem::testing::Linear;

    #[test]
    fn converges_to_the_least_squares_answer_of_a_linear_problem() {
        let truth = [0.3, -0.2, 0.05, 0.1];
        let problem = Linear::new(&truth, 60);
        let opts = EkfOptions {
            p0: 1.0,
            q: 0.0,
            r: 1e-6,
            passes: 3,
            ..EkfOptions::default()
        };
        let (z, history) = ekf_sequential(&problem, &opts, &vec![opts.p0; problem.dim()]);
        for (a, b) in z.iter().zip(&truth) {
            assert!((a - b).abs() < 1e-4, "{z:?}");
        }
        assert!(history.last().unwrap() < &1e-4);
    }
}

//! The paper's extended Kalman filter (equations 7–11).
//!
//! The parameters are a static state (`eta_k|k-1 = eta_k-1|k-1`); each training point is one
//! predict/update step with the cable length (a tracker's point: its 3 or 6 rows at once)
//! as the measurement; a pass over all points is
//! one iteration, and every pass starts again from the initial covariance (Algorithm 1,
//! lines 4–6), visiting the points in a seeded random order. For the cable the state is
//! kept in SI units (metres, radians), the units of the authors' published code; their
//! defaults of P, Q and R (1e-6 I, 1e-6 I and 1e-4 I: 1 mm or 1 mrad per parameter and a
//! 10 mm measurement sigma) are this type's defaults. The calibration's EKF (see
//! `MethodSettings`) starts instead from the prior's variances, with Q = 0 and the start's
//! residual variance as R.

use super::Fit;
use super::problem::{ModelSequence, Sequential};
use super::rows::RowModel;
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
/// RMSE history (start, then after each pass). A measurement of several rows (a tracker's
/// point) is one update with its rows' noise independent.
pub fn ekf_sequential(
    problem: &impl Sequential,
    opts: &EkfOptions,
    p0: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let k = problem.dim();
    assert_eq!(p0.len(), k, "one initial variance per state");
    let m = problem.rows_per_measurement().max(1);
    let mut z = vec![0.0; k];
    let mut history = vec![problem.report_rmse(&z)];
    let mut grad = vec![0.0; k * m];
    let mut res = vec![0.0; m];
    let mut order = PassOrder::new(problem.len() / m, opts.shuffle, opts.seed);
    for _ in 0..opts.passes {
        // Algorithm 1, line 5: every pass starts from the initial covariance.
        let mut p = DMatrix::from_diagonal(&DVector::from_column_slice(p0));
        for &i in order.next_pass() {
            // Prediction (equations 7-8): the state is static, the covariance grows by Q.
            for d in 0..k {
                p[(d, d)] += opts.q;
            }
            if m == 1 {
                let residual = problem.residual_gradient(&z, i, &mut grad);
                scalar_update(&mut p, &mut z, &grad, residual, opts.r);
            } else {
                problem.measurement_gradient(&z, i, &mut res, &mut grad);
                let h = DMatrix::from_row_slice(m, k, &grad);
                vector_update(&mut p, &mut z, &h, &res, opts.r);
            }
        }
        history.push(problem.report_rmse(&z));
    }
    (z, history)
}

/// Gain and update (equations 9-11) for one scalar measurement with gradient `grad`:
/// (I - K H) P = P - (P H^T)(P H^T)^T / s, which stays symmetric.
fn scalar_update(p: &mut DMatrix<f64>, z: &mut [f64], grad: &[f64], residual: f64, r: f64) {
    let h = DVector::from_column_slice(grad);
    let ph = &*p * &h;
    let s = h.dot(&ph) + r;
    for (zd, g) in z.iter_mut().zip(ph.iter()) {
        *zd -= g / s * residual;
    }
    p.ger(-1.0 / s, &ph, &ph, 1.0);
}

/// Equations 9-11 for a measurement of several rows with Jacobian `h` and noise `r I`:
/// `K = P Hᵀ S⁻¹`, `S = H P Hᵀ + r I`, and `P - K S Kᵀ`, kept symmetric. A singular `S`
/// (no noise, rows that see nothing) skips the update.
fn vector_update(p: &mut DMatrix<f64>, z: &mut [f64], h: &DMatrix<f64>, res: &[f64], r: f64) {
    let ph_t = &*p * h.transpose();
    let mut s = h * &ph_t;
    for d in 0..s.nrows() {
        s[(d, d)] += r;
    }
    let Some(chol) = s.cholesky() else {
        return;
    };
    // Kᵀ = S⁻¹ (P Hᵀ)ᵀ.
    let k_t = chol.solve(&ph_t.transpose());
    let step = k_t.transpose() * DVector::from_column_slice(res);
    for (zd, dz) in z.iter_mut().zip(step.iter()) {
        *zd -= dz;
    }
    *p -= &ph_t * &k_t;
    let sym = (&*p + p.transpose()) * 0.5;
    *p = sym;
}

/// Runs `filter` (a Kalman-type filter over sequential measurements: the EKF or the UKF)
/// from `x0` over the free parameters `cols` of a row model, in SI units.
pub fn filter_fit(
    filter: impl Fn(&ModelSequence<'_>, &EkfOptions) -> (Vec<f64>, Vec<f64>),
    model: &dyn RowModel,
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

/// Runs the EKF from `x0` over the free parameters `cols` of a row model, every pass
/// starting from the initial variances `p0` (SI units, one per column).
pub fn ekf(model: &dyn RowModel, x0: &[f64], cols: &[usize], opts: &EkfOptions, p0: &[f64]) -> Fit {
    filter_fit(|s, o| ekf_sequential(s, o, p0), model, x0, cols, opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::solve::problem::testing::recovers_linear_states;

    #[test]
    fn converges_to_the_least_squares_answer_of_a_linear_problem() {
        recovers_linear_states(|problem, opts| {
            ekf_sequential(problem, opts, &vec![opts.p0; problem.dim()]).0
        });
    }
}

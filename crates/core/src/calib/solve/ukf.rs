//! The unscented Kalman filter over the parameters (the paper's M3): the same static-state
//! filter, passes, order and P, Q, R as the EKF, but the measurement is propagated through
//! 2n + 1 sigma points (scaled unscented transform, alpha = 0.01, beta = 2, kappa = 0)
//! instead of being linearised.

use super::Fit;
use super::ekf::{EkfOptions, PassOrder, filter_fit};
use super::problem::Sequential;
use super::rows::RowModel;
use nalgebra::{DMatrix, DVector};

const ALPHA: f64 = 1e-2;
const BETA: f64 = 2.0;
const KAPPA: f64 = 0.0;

/// The unscented transform's weights for a state of `k` dimensions: the spread factor
/// `k + λ`, the mean's and covariance's weights of the centre point, and every other
/// point's weight.
struct Weights {
    spread: f64,
    wm0: f64,
    wc0: f64,
    wi: f64,
}

impl Weights {
    fn new(k: usize) -> Self {
        let nf = k as f64;
        let lambda = ALPHA * ALPHA * (nf + KAPPA) - nf;
        let wm0 = lambda / (nf + lambda);
        Weights {
            spread: nf + lambda,
            wm0,
            wc0: wm0 + 1.0 - ALPHA * ALPHA + BETA,
            wi: 1.0 / (2.0 * (nf + lambda)),
        }
    }

    fn covariance(&self, j: usize) -> f64 {
        if j == 0 { self.wc0 } else { self.wi }
    }
}

/// The lower Cholesky factor of `P (k + λ)`. Rounding can cost P its positive
/// definiteness: then its symmetry is restored and a little added to the diagonal.
/// `None` if even that fails (the measurement is skipped).
fn sigma_root(p: &mut DMatrix<f64>, spread: f64, p0: f64) -> Option<DMatrix<f64>> {
    if let Some(c) = (&*p * spread).cholesky() {
        return Some(c.l());
    }
    let k = p.nrows();
    *p = (&*p + p.transpose()) * 0.5 + DMatrix::identity(k, k) * p0 * 1e-9;
    (&*p * spread).cholesky().map(|c| c.l())
}

/// One measurement update: the problem and measurement `i`, the weights, the sigma
/// points' spread (the factor of [`sigma_root`]) and the noise variance of a row.
struct Update<'a, P> {
    problem: &'a P,
    i: usize,
    weights: &'a Weights,
    root: &'a DMatrix<f64>,
    noise: f64,
}

/// Sigma point `j` of `2k + 1` around `z`.
fn sigma(z: &DVector<f64>, root: &DMatrix<f64>, j: usize) -> DVector<f64> {
    let k = z.len();
    if j == 0 {
        z.clone()
    } else if j <= k {
        z + root.column(j - 1)
    } else {
        z - root.column(j - 1 - k)
    }
}

/// Runs the UKF on sequential measurements from `z = 0`. A measurement of several rows (a
/// tracker's point) is one update with its rows' noise independent.
pub fn ukf_sequential(problem: &impl Sequential, opts: &EkfOptions) -> (Vec<f64>, Vec<f64>) {
    let k = problem.dim();
    let mut z = DVector::zeros(k);
    let mut history = vec![problem.report_rmse(z.as_slice())];
    if k == 0 {
        return (z.as_slice().to_vec(), history);
    }
    let w = Weights::new(k);
    let m = problem.rows_per_measurement().max(1);
    let mut order = PassOrder::new(problem.len() / m, opts.shuffle, opts.seed);
    for _ in 0..opts.passes {
        let mut p = DMatrix::identity(k, k) * opts.p0;
        for &i in order.next_pass() {
            for d in 0..k {
                p[(d, d)] += opts.q;
            }
            let Some(root) = sigma_root(&mut p, w.spread, opts.p0) else {
                continue;
            };
            let update = Update {
                problem,
                i,
                weights: &w,
                root: &root,
                noise: opts.r,
            };
            if m == 1 {
                update.scalar(&mut z, &mut p);
            } else {
                update.vector(&mut z, &mut p);
            }
        }
        history.push(problem.report_rmse(z.as_slice()));
    }
    (z.as_slice().to_vec(), history)
}

impl<P: Sequential> Update<'_, P> {
    /// The update on one scalar measurement.
    fn scalar(&self, z: &mut DVector<f64>, p: &mut DMatrix<f64>) {
        let (problem, i) = (self.problem, self.i);
        let (w, root, r) = (self.weights, self.root, self.noise);
        let y: Vec<f64> = (0..2 * z.len() + 1)
            .map(|j| problem.residual(sigma(z, root, j).as_slice(), i))
            .collect();
        let mean = w.wm0 * y[0] + w.wi * y[1..].iter().sum::<f64>();
        let mut pyy = r;
        let mut pxy = DVector::zeros(z.len());
        for (j, &yj) in y.iter().enumerate() {
            let wj = w.covariance(j);
            pyy += wj * (yj - mean).powi(2);
            pxy += (sigma(z, root, j) - &*z) * (wj * (yj - mean));
        }
        let gain = pxy / pyy;
        // The measured residual is zero: innovation = 0 - predicted residual.
        *z -= &gain * mean;
        *p -= &gain * gain.transpose() * pyy;
    }

    /// The update on a measurement of several rows, noise `r I`.
    fn vector(&self, z: &mut DVector<f64>, p: &mut DMatrix<f64>) {
        let (problem, i) = (self.problem, self.i);
        let (w, root, r) = (self.weights, self.root, self.noise);
        let (k, m) = (z.len(), problem.rows_per_measurement());
        let mut y = DMatrix::zeros(m, 2 * k + 1);
        let mut row = vec![0.0; m];
        for j in 0..2 * k + 1 {
            problem.measurement_residuals(sigma(z, root, j).as_slice(), i, &mut row);
            y.column_mut(j).copy_from_slice(&row);
        }
        let mean = y.column(0) * w.wm0 + y.columns(1, 2 * k).column_sum() * w.wi;
        let mut pyy = DMatrix::identity(m, m) * r;
        let mut pxy = DMatrix::zeros(k, m);
        for j in 0..2 * k + 1 {
            let dy = y.column(j) - &mean;
            let dx = sigma(z, root, j) - &*z;
            pyy += &dy * dy.transpose() * w.covariance(j);
            pxy += dx * dy.transpose() * w.covariance(j);
        }
        let Some(chol) = pyy.clone().cholesky() else {
            return;
        };
        // Kᵀ = Pyy⁻¹ Pxyᵀ; the measured residual is zero, so the innovation is -mean.
        let gain = chol.solve(&pxy.transpose()).transpose();
        *z -= &gain * mean;
        *p -= &gain * pyy * gain.transpose();
        let sym = (&*p + p.transpose()) * 0.5;
        *p = sym;
    }
}

/// Runs the UKF from `x0` over the free parameters `cols` of a row model.
pub fn ukf(model: &dyn RowModel, x0: &[f64], cols: &[usize], opts: &EkfOptions) -> Fit {
    filter_fit(|s, o| ukf_sequential(s, o), model, x0, cols, opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::solve::problem::testing::recovers_linear_states;

    #[test]
    fn agrees_with_least_squares_on_a_linear_problem() {
        recovers_linear_states(|problem, opts| ukf_sequential(problem, opts).0);
    }
}

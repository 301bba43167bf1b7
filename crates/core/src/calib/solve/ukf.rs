//! The unscented Kalman filter over the parameters (the paper's M3): the same static-state
//! filter, passes, order and P, Q, R as the EKF, but the measurement is propagated through
//! 2n + 1 sigma points (scaled unscented transform, alpha = 0.01, beta = 2, kappa = 0)
//! instead of being linearised.

use super::Fit;
use super::ekf::{EkfOptions, PassOrder, filter_fit};
use super::problem::Sequential;
use crate::calib::residual::MeasurementModel;
use nalgebra::{DMatrix, DVector};

const ALPHA: f64 = 1e-2;
const BETA: f64 = 2.0;
const KAPPA: f64 = 0.0;

/// Runs the UKF on sequential measurements from `z = 0`.
pub fn ukf_sequential(problem: &impl Sequential, opts: &EkfOptions) -> (Vec<f64>, Vec<f64>) {
    let k = problem.dim();
    let mut z = DVector::zeros(k);
    let mut history = vec![problem.report_rmse(z.as_slice())];
    if k == 0 {
        return (z.as_slice().to_vec(), history);
    }
    let nf = k as f64;
    let lambda = ALPHA * ALPHA * (nf + KAPPA) - nf;
    let wm0 = lambda / (nf + lambda);
    let wc0 = wm0 + 1.0 - ALPHA * ALPHA + BETA;
    let wi = 1.0 / (2.0 * (nf + lambda));
    let mut order = PassOrder::new(problem.len(), opts.shuffle, opts.seed);
    let mut y = vec![0.0; 2 * k + 1];
    for _ in 0..opts.passes {
        let mut p = DMatrix::identity(k, k) * opts.p0;
        for &i in order.next_pass() {
            for d in 0..k {
                p[(d, d)] += opts.q;
            }
            let scaled = &p * (nf + lambda);
            let root = match scaled.clone().cholesky() {
                Some(c) => c.l(),
                None => {
                    // Rounding can cost P its positive definiteness: restore symmetry, add a
                    // little to the diagonal and carry on.
                    p = (&p + p.transpose()) * 0.5 + DMatrix::identity(k, k) * opts.p0 * 1e-9;
                    match (&p * (nf + lambda)).cholesky() {
                        Some(c) => c.l(),
                        None => continue,
                    }
                }
            };
            let sigma = |j: usize| -> DVector<f64> {
                if j == 0 {
                    z.clone()
                } else if j <= k {
                    &z + root.column(j - 1)
                } else {
                    &z - root.column(j - 1 - k)
                }
            };
            for (j, yj) in y.iter_mut().enumerate() {
                *yj = problem.residual(sigma(j).as_slice(), i);
            }
            let mean = wm0 * y[0] + wi * y[1..].iter().sum::<f64>();
            let mut pyy = opts.r;
            let mut pxy = DVector::zeros(k);
            for (j, &yj) in y.iter().enumerate() {
                let w = if j == 0 { wc0 } else { wi };
                pyy += w * (yj - mean).powi(2);
                pxy += (sigma(j) - &z) * (w * (yj - mean));
            }
            let gain = pxy / pyy;
            // The measured residual is zero: innovation = 0 - predicted residual.
            z -= &gain * mean;
            p -= &gain * gain.transpose() * pyy;
        }
        history.push(problem.report_rmse(z.as_slice()));
    }
    (z.as_slice().to_vec(), history)
}

/// Runs the UKF from `x0` over the free parameters `cols` of the cable model.
pub fn ukf(model: &MeasurementModel<'_>, x0: &[f64], cols: &[usize], opts: &EkfOptions) -> Fit {
    filter_fit(|s, o| ukf_sequential(s, o), model, x0, cols, opts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::solve::problem::testing::Linear;

    #[test]
    fn agrees_with_least_squares_on_a_linear_problem() {
        let truth = [0.3, -0.2, 0.05];
        let problem = Linear::new(&truth, 50);
        let opts = EkfOptions {
            p0: 1.0,
            q: 0.0,
            r: 1e-6,
            passes: 3,
            ..EkfOptions::default()
        };
        let (z, _) = ukf_sequential(&problem, &opts);
        for (a, b) in z.iter().zip(&truth) {
            assert!((a - b).abs() < 1e-4, "{z:?}");
        }
    }
}

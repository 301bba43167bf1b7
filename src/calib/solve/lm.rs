//! Levenberg–Marquardt with the analytic Jacobian, solved through the SVD of the scaled
//! Jacobian: the damping can be retried without refactorising, and directions whose
//! singular value vanishes (relative to `truncation`) are never stepped along.
//!
//! An optional Gaussian prior adds rows `w_j (x_j - centre_j) / scale_j` to the residuals,
//! which makes the fit the maximum a posteriori estimate for a prior standard deviation of
//! `noise / w_j` solver units per parameter.

use super::{Fit, apply};
use crate::calib::residual::CableModel;
use nalgebra::{DMatrix, DVector};

/// Settings of the LM solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub cost_tolerance: f64,
    /// Stop when the step is smaller than this (solver units).
    pub step_tolerance: f64,
    /// Directions whose singular value is below this fraction of the largest are held.
    pub truncation: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 5000,
            cost_tolerance: 1e-12,
            step_tolerance: 1e-10,
            truncation: 1e-12,
        }
    }
}

/// A Gaussian prior on the free parameters: centre (full vector) and per-column weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    pub centre: Vec<f64>,
    pub weight: Vec<f64>,
}

struct Stacked<'a> {
    model: &'a CableModel<'a>,
    cols: &'a [usize],
    scale: &'a [f64],
    prior: Option<&'a Prior>,
}

impl Stacked<'_> {
    fn rows(&self) -> usize {
        self.model.len() + self.prior.map_or(0, |_| self.cols.len())
    }

    fn prior_rows(&self, x: &[f64], r: &mut [f64]) {
        if let Some(p) = self.prior {
            let n = self.model.len();
            for (k, (&c, &s)) in self.cols.iter().zip(self.scale).enumerate() {
                r[n + k] = p.weight[k] * (x[c] - p.centre[c]) / s;
            }
        }
    }

    fn evaluate(&self, x: &[f64], r: &mut [f64], jac: &mut DMatrix<f64>) {
        let n = self.model.len();
        let mut data_jac = DMatrix::zeros(n, self.cols.len());
        self.model
            .jacobian(x, self.cols, self.scale, &mut r[..n], &mut data_jac);
        jac.view_mut((0, 0), (n, self.cols.len()))
            .copy_from(&data_jac);
        if let Some(p) = self.prior {
            for k in 0..self.cols.len() {
                jac[(n + k, k)] = p.weight[k];
            }
        }
        self.prior_rows(x, r);
    }

    fn cost(&self, x: &[f64]) -> f64 {
        let n = self.model.len();
        let mut r = vec![0.0; self.rows()];
        self.model.residuals(x, &mut r[..n]);
        self.prior_rows(x, &mut r);
        r.iter().map(|v| v * v).sum()
    }
}

/// Minimises the sum of squared residuals (plus the prior, if any) over the parameters
/// `cols` in solver units `scale`. The history holds the data RMSE only.
pub fn levenberg_marquardt(
    model: &CableModel<'_>,
    x0: &[f64],
    cols: &[usize],
    scale: &[f64],
    opts: &LmOptions,
    prior: Option<&Prior>,
) -> Fit {
    let n = model.len();
    let k = cols.len();
    let problem = Stacked {
        model,
        cols,
        scale,
        prior,
    };
    let data_rmse = |x: &[f64]| model.cost(x).sqrt();
    let mut x = x0.to_vec();
    let mut r = vec![0.0; problem.rows()];
    let mut jac = DMatrix::zeros(problem.rows(), k);
    let mut history = vec![data_rmse(&x)];
    if k == 0 || n == 0 {
        return Fit {
            x,
            iterations: 0,
            history,
            correction: None,
            prior: None,
        };
    }
    problem.evaluate(&x, &mut r, &mut jac);
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let mut lambda = -1.0;
    let mut nu = 2.0;
    let mut iterations = 0;
    'outer: while iterations < opts.max_iterations {
        iterations += 1;
        // Column norms make the damping scale-invariant (Marquardt's choice of D).
        let norms: Vec<f64> = jac
            .column_iter()
            .map(|c| c.norm().max(f64::MIN_POSITIVE))
            .collect();
        let mut scaled = jac.clone();
        for (mut c, &d) in scaled.column_iter_mut().zip(&norms) {
            c /= d;
        }
        let svd = scaled.svd(true, true);
        let (u, v_t, s) = (svd.u.expect("U"), svd.v_t.expect("V"), svd.singular_values);
        let smax = s.max();
        if smax <= 0.0 {
            break;
        }
        let g = u.transpose() * DVector::from_column_slice(&r);
        if lambda < 0.0 {
            lambda = 1e-3 * smax * smax;
        }
        loop {
            let mut coef = DVector::zeros(s.len());
            let mut predicted = 0.0;
            for i in 0..s.len() {
                if s[i] > opts.truncation * smax {
                    coef[i] = -s[i] * g[i] / (s[i] * s[i] + lambda);
                    // Decrease of the linear model: -(2 s g c + s^2 c^2).
                    predicted -= 2.0 * s[i] * g[i] * coef[i] + s[i] * s[i] * coef[i] * coef[i];
                }
            }
            let mut step = v_t.transpose() * coef;
            for (v, &d) in step.iter_mut().zip(&norms) {
                *v /= d;
            }
            let trial = apply(&x, cols, scale, step.as_slice());
            let trial_cost = problem.cost(&trial);
            if trial_cost.is_finite() && trial_cost < cost {
                let gain = (cost - trial_cost) / cost.max(f64::MIN_POSITIVE);
                let rho = (cost - trial_cost) / predicted.max(f64::MIN_POSITIVE);
                x = trial;
                // Nielsen's update: shrink the damping more after a step the model predicted well.
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                lambda = lambda.max(1e-15 * smax * smax);
                nu = 2.0;
                problem.evaluate(&x, &mut r, &mut jac);
                cost = r.iter().map(|v| v * v).sum();
                history.push(data_rmse(&x));
                if gain < opts.cost_tolerance || step.norm() < opts.step_tolerance {
                    break 'outer;
                }
                break;
            }
            lambda *= nu;
            nu *= 2.0;
            if lambda > 1e12 * smax * smax || step.norm() < opts.step_tolerance {
                break 'outer;
            }
        }
    }
    Fit {
        x,
        iterations,
        history,
        correction: None,
        prior: None,
    }
}

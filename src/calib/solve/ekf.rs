//! The paper's extended Kalman filter (equations 7–11) over the free parameters.
//!
//! The parameters are a static state (`eta_k|k-1 = eta_k-1|k-1`); each training point is one
//! predict/update step with the cable length as the measurement; a pass over all points is
//! one iteration, and every pass starts again from the initial covariance (Algorithm 1,
//! lines 4–6), visiting the points in a seeded random order. The state is kept in SI units (metres, radians), the units of the authors'
//! published code, so the default P, Q and R of 1e-6 I, 1e-6 I and 1e-4 I mean a prior of
//! 1 mm or 1 mrad per parameter and a measurement sigma of 10 mm.

use super::{Fit, apply};
use crate::calib::params::Layout;
use crate::calib::residual::CableModel;
use crate::calib::rng::Rng;
use nalgebra::{DMatrix, DVector};

/// Settings of the EKF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfOptions {
    /// Initial error covariance, times I (SI units).
    pub p0: f64,
    /// Process noise per step, times I.
    pub q: f64,
    /// Measurement noise variance (m^2).
    pub r: f64,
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
            passes: 20,
            shuffle: true,
            seed: 1,
        }
    }
}

/// SI unit of each free parameter, in internal units (1000 mm per metre, 1 rad per rad).
fn si_scale(layout: &Layout, cols: &[usize]) -> Vec<f64> {
    cols.iter()
        .map(|&j| {
            let info = &layout.params[j];
            if info.is_angle || info.group == crate::calib::params::Group::Gain {
                1.0
            } else {
                1000.0
            }
        })
        .collect()
}

/// Runs the EKF from `x0` over the free parameters `cols`.
pub fn ekf(model: &CableModel<'_>, x0: &[f64], cols: &[usize], opts: &EkfOptions) -> Fit {
    let layout = model.layout;
    let k = cols.len();
    let scale = si_scale(layout, cols);
    let rmse = |x: &[f64]| model.cost(x).sqrt();
    let mut x = x0.to_vec();
    let mut history = vec![rmse(&x)];
    let mut grad = vec![0.0; layout.len()];
    let mut h = DVector::zeros(k);
    let mut rng = Rng::new(opts.seed);
    let mut order: Vec<usize> = (0..model.len()).collect();
    for _ in 0..opts.passes {
        // Algorithm 1, line 5: every pass starts from the initial covariance.
        let mut p = DMatrix::identity(k, k) * opts.p0;
        if opts.shuffle {
            rng.shuffle(&mut order);
        }
        for &i in &order {
            // Prediction (equations 7-8): the state is static, the covariance grows by Q.
            for d in 0..k {
                p[(d, d)] += opts.q;
            }
            // Linearisation: H in metres of cable per SI unit of each parameter.
            let residual_mm = model.gradient(&x, i, &mut grad);
            for (d, &c) in cols.iter().enumerate() {
                h[d] = grad[c] * scale[d] / 1000.0;
            }
            // Gain and update (equations 9-11). With a scalar measurement,
            // (I - K H) P = P - (P H^T)(P H^T)^T / s, which stays symmetric.
            let ph = &p * &h;
            let s = h.dot(&ph) + opts.r;
            let innovation = -residual_mm / 1000.0;
            let dz: Vec<f64> = ph.iter().map(|g| g / s * innovation).collect();
            x = apply(&x, cols, &scale, &dz);
            p.ger(-1.0 / s, &ph, &ph, 1.0);
        }
        history.push(rmse(&x));
    }
    Fit {
        x,
        iterations: opts.passes,
        history,
    }
}

//! Identification methods. Each one starts from a full parameter vector, moves only the
//! free parameters (chosen by the identifiability analysis) and reports its training RMSE
//! after every iteration, so that convergence is comparable across methods. Every method
//! returns a [`Fit`]; LM solves any [`lm::LeastSquares`] problem.
//!
//! The methods see a calibration only through [`rows::RowModel`]: residual rows over a
//! parameter vector. What a parameter means, and the scales below, are the caller's.
//!
//! # Units
//! - **Full vector** `x` (the calibration's `Layout`): millimetres for lengths (DH a and d, anchor,
//!   attachment point, session offsets), radians for angles (DH α, θ, β, joint harmonics),
//!   a dimensionless fraction for the cable gain, radians per metre of lever arm for a
//!   compliance. Robot files and reports show degrees, ppm and mdeg/m instead.
//! - **Solver units** (`Layout::solver_scale`): a free column `c` moves by `scale[c]` per unit: 1 mm,
//!   1 mrad, 100 ppm, 1 mrad/m, so that the scaled Jacobian's columns are of comparable
//!   size. `apply(x0, cols, scale, z)` maps a step `z` in solver units back to `x`.
//! - **Whitened coordinates** ([`space::Coordinates::Whitened`]): for the derivative-free
//!   searches, `z = T w` with `T = sqrt(N) V S^-1` from the SVD of the scaled Jacobian, so
//!   that one unit of `w` is about one millimetre of RMSE in every direction.
//! - **Residuals**: millimetres of cable length (and, for a prior, prior rows in the same
//!   units of noise). SI units appear nowhere inside the solvers.

pub mod anneal;
pub mod bas;
pub mod ekf;
pub mod evolution;
pub mod lm;
pub mod particle;
pub mod problem;
pub mod rbf;
pub mod rows;
pub mod space;
pub mod swarm;
pub mod ukf;

/// Outcome of one identification run.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// Full parameter vector.
    pub x: Vec<f64>,
    /// Iterations performed (the method's own unit: LM steps, EKF passes, BAS moves).
    pub iterations: usize,
    /// Training RMSE (mm) at the start and after each iteration.
    pub history: Vec<f64>,
    /// A learned position-error model on top of the kinematics (the RBF method only).
    pub correction: Option<rbf::RbfNet>,
    /// The Gaussian prior the final iterations minimised under (LM with a prior only): the
    /// uncertainty of the estimate is taken from the same normal equations.
    pub prior: Option<lm::Prior>,
}

impl Fit {
    /// Iterations to converge, by the one rule used for every method: the first iteration
    /// after which the training RMSE stays within 1% of its final value.
    pub fn iterations_to_converge(&self) -> usize {
        let Some(&last) = self.history.last() else {
            return 0;
        };
        let band = 0.01 * last.abs();
        let mut k = self.history.len() - 1;
        while k > 0 && (self.history[k - 1] - last).abs() <= band {
            k -= 1;
        }
        k
    }
}

/// Implements `with_seed` for option structs that carry a `seed` field.
macro_rules! seeded {
    ($($t:ty),*) => {$(
        impl $t {
            /// The same settings with another seed.
            pub fn with_seed(self, seed: u64) -> Self {
                Self { seed, ..self }
            }
        }
    )*};
}

seeded!(
    bas::BasOptions,
    swarm::PsoOptions,
    evolution::DeOptions,
    evolution::GaOptions,
    anneal::SaOptions,
    particle::PfOptions
);

/// `x0` moved by `z` (solver units) along the free parameters `cols`.
pub fn apply(x0: &[f64], cols: &[usize], scale: &[f64], z: &[f64]) -> Vec<f64> {
    let mut x = x0.to_vec();
    for ((&c, &s), &v) in cols.iter().zip(scale).zip(z) {
        x[c] += s * v;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_rule_counts_to_the_one_percent_band() {
        let fit = Fit {
            x: vec![],
            iterations: 5,
            history: vec![10.0, 5.0, 1.02, 1.005, 1.0, 1.0],
            correction: None,
            prior: None,
        };
        assert_eq!(fit.iterations_to_converge(), 3);
        let flat = Fit {
            x: vec![],
            iterations: 0,
            history: vec![1.0],
            correction: None,
            prior: None,
        };
        assert_eq!(flat.iterations_to_converge(), 0);
    }
}

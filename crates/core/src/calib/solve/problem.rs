//! The two shapes of problem the identification methods work on, so that each method is
//! written once and tested on small problems with known answers:
//! - [`Objective`]: a cost over a search space with a projection onto its bounds
//!   (BAS, QIBAS, PSO, DE, GA, SA);
//! - [`Sequential`]: measurements taken one at a time (EKF, UKF, PF), each of one row (a
//!   cable length) or several (a tracker's point).

use super::apply;
use super::rows::RowModel;
use super::space::SearchSpace;

/// A cost to minimise over `dim()` variables; the start is the origin.
pub trait Objective {
    fn dim(&self) -> usize;
    fn cost(&self, w: &[f64]) -> f64;
    /// Projection onto the feasible set (identity when unbounded).
    fn project(&self, w: &[f64]) -> Vec<f64> {
        w.to_vec()
    }
}

impl Objective for SearchSpace<'_> {
    fn dim(&self) -> usize {
        SearchSpace::dim(self)
    }
    fn cost(&self, w: &[f64]) -> f64 {
        SearchSpace::cost(self, w)
    }
    fn project(&self, w: &[f64]) -> Vec<f64> {
        SearchSpace::project(self, w)
    }
}

/// Scalar measurements of a state `z` (the start is the origin), taken one at a time.
pub trait Sequential {
    fn dim(&self) -> usize;
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Predicted minus measured value of measurement `i` at `z`.
    fn residual(&self, z: &[f64], i: usize) -> f64;
    /// As `residual`, with its gradient with respect to `z`.
    fn residual_gradient(&self, z: &[f64], i: usize, grad: &mut [f64]) -> f64;
    /// Residuals of the measurements `idx` at `z` (override when a batch is cheaper).
    fn residuals(&self, z: &[f64], idx: &[usize], out: &mut [f64]) {
        for (o, &i) in out.iter_mut().zip(idx) {
            *o = self.residual(z, i);
        }
    }
    /// Rows of one measurement: 1 for a cable length, 3 or 6 for a tracker's point. The
    /// filters update on a whole measurement at once; `len()` counts rows, a multiple of it.
    fn rows_per_measurement(&self) -> usize {
        1
    }
    /// The rows of measurement `g` (rows `g m .. g m + m`) at `z`, and their gradients
    /// row by row (`jac[r * dim + k]`).
    fn measurement_gradient(&self, z: &[f64], g: usize, res: &mut [f64], jac: &mut [f64]) {
        let (m, k) = (self.rows_per_measurement(), self.dim());
        let mut grad = vec![0.0; k];
        for r in 0..m {
            res[r] = self.residual_gradient(z, g * m + r, &mut grad);
            jac[r * k..(r + 1) * k].copy_from_slice(&grad);
        }
    }
    /// The rows of measurement `g` at `z`.
    fn measurement_residuals(&self, z: &[f64], g: usize, out: &mut [f64]) {
        let m = self.rows_per_measurement();
        let idx: Vec<usize> = (g * m..(g + 1) * m).collect();
        self.residuals(z, &idx, out);
    }
    /// RMSE over all measurements, in the unit that reports convergence (mm).
    fn report_rmse(&self, z: &[f64]) -> f64;
    /// Projection onto the feasible states (identity when unbounded).
    fn project(&self, z: &[f64]) -> Vec<f64> {
        z.to_vec()
    }
}

/// A row model as sequential measurements of the free parameters in SI units (metres,
/// radians; a ratio as it is) with residuals in metres.
#[derive(Debug, Clone)]
pub struct ModelSequence<'a> {
    model: &'a dyn RowModel,
    x0: Vec<f64>,
    cols: Vec<usize>,
    si: Vec<f64>,
}

impl<'a> ModelSequence<'a> {
    pub fn new(model: &'a dyn RowModel, x0: &[f64], cols: &[usize]) -> Self {
        ModelSequence {
            model,
            x0: x0.to_vec(),
            cols: cols.to_vec(),
            si: model.si_units(cols),
        }
    }

    /// Full parameter vector of the SI state `z`.
    pub fn params(&self, z: &[f64]) -> Vec<f64> {
        apply(&self.x0, &self.cols, &self.si, z)
    }
}

impl Sequential for ModelSequence<'_> {
    fn dim(&self) -> usize {
        self.cols.len()
    }
    fn len(&self) -> usize {
        self.model.len()
    }
    fn residual(&self, z: &[f64], i: usize) -> f64 {
        self.model.residual_at(&self.params(z), i) / 1000.0
    }
    fn residual_gradient(&self, z: &[f64], i: usize, grad: &mut [f64]) -> f64 {
        let mut full = vec![0.0; self.model.parameters()];
        let r = self.model.gradient(&self.params(z), i, &mut full);
        for ((g, &c), &s) in grad.iter_mut().zip(&self.cols).zip(&self.si) {
            *g = full[c] * s / 1000.0;
        }
        r / 1000.0
    }
    fn residuals(&self, z: &[f64], idx: &[usize], out: &mut [f64]) {
        self.model.residuals_of(&self.params(z), idx, out);
        out.iter_mut().for_each(|r| *r /= 1000.0);
    }
    fn rows_per_measurement(&self) -> usize {
        self.model.rows()
    }
    fn measurement_gradient(&self, z: &[f64], g: usize, res: &mut [f64], jac: &mut [f64]) {
        let k = self.cols.len();
        let mut full = vec![[0.0; 6]; self.model.parameters()];
        let rows = self.model.point_gradient(&self.params(z), g, &mut full);
        for (r, out) in res.iter_mut().enumerate() {
            *out = rows[r] / 1000.0;
            for (d, (&c, &s)) in self.cols.iter().zip(&self.si).enumerate() {
                jac[r * k + d] = full[c][r] * s / 1000.0;
            }
        }
    }
    fn report_rmse(&self, z: &[f64]) -> f64 {
        self.model.cost(&self.params(z)).sqrt()
    }
}

/// The search space as sequential measurements (residuals in mm), for filters that work
/// in the whitened coordinates of the derivative-free methods.
#[derive(Debug, Clone)]
pub struct SpaceSequence<'a> {
    pub space: &'a SearchSpace<'a>,
    pub model: &'a dyn RowModel,
}

impl Sequential for SpaceSequence<'_> {
    fn dim(&self) -> usize {
        self.space.dim()
    }
    fn len(&self) -> usize {
        self.model.len()
    }
    fn residual(&self, z: &[f64], i: usize) -> f64 {
        self.model.residual_at(&self.space.params(z), i)
    }
    fn residual_gradient(&self, z: &[f64], i: usize, grad: &mut [f64]) -> f64 {
        // Central differences in the search space: only used by tests and diagnostics; the
        // filters that run on this space need residuals alone.
        let h = 1e-6;
        let mut zp = z.to_vec();
        for k in 0..z.len() {
            zp[k] = z[k] + h;
            let rp = self.residual(&zp, i);
            zp[k] = z[k] - h;
            let rm = self.residual(&zp, i);
            zp[k] = z[k];
            grad[k] = (rp - rm) / (2.0 * h);
        }
        self.residual(z, i)
    }
    fn residuals(&self, z: &[f64], idx: &[usize], out: &mut [f64]) {
        self.model.residuals_of(&self.space.params(z), idx, out);
    }
    fn rows_per_measurement(&self) -> usize {
        self.model.rows()
    }
    fn report_rmse(&self, z: &[f64]) -> f64 {
        self.space.cost(z).sqrt()
    }
    fn project(&self, z: &[f64]) -> Vec<f64> {
        self.space.project(z)
    }
}

#[cfg(test)]
pub mod testing {
    //! Small problems with known answers for the methods' unit tests.
    use super::{Objective, Sequential};

    /// `f(w) = sum_k c_k (w_k - m_k)^2 + f0`, optionally boxed to `[-bound, bound]`.
    pub struct Bowl {
        pub centre: Vec<f64>,
        pub curvature: Vec<f64>,
        pub floor: f64,
        pub bound: Option<f64>,
    }

    impl Bowl {
        pub fn new(centre: Vec<f64>) -> Self {
            let n = centre.len();
            Bowl {
                centre,
                curvature: (0..n).map(|k| 1.0 + 0.5 * k as f64).collect(),
                floor: 0.0,
                bound: None,
            }
        }
        pub fn distance(&self, w: &[f64]) -> f64 {
            w.iter()
                .zip(&self.centre)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        }
    }

    impl Objective for Bowl {
        fn dim(&self) -> usize {
            self.centre.len()
        }
        fn cost(&self, w: &[f64]) -> f64 {
            self.floor
                + w.iter()
                    .zip(&self.centre)
                    .zip(&self.curvature)
                    .map(|((a, m), c)| c * (a - m).powi(2))
                    .sum::<f64>()
        }
        fn project(&self, w: &[f64]) -> Vec<f64> {
            match self.bound {
                Some(b) => w.iter().map(|v| v.clamp(-b, b)).collect(),
                None => w.to_vec(),
            }
        }
    }

    /// Checks that a Kalman-type filter (`run`: problem and options to state) recovers the
    /// state of a linear problem with exact measurements, one row per measurement and three.
    pub fn recovers_linear_states(
        run: impl Fn(&Linear, &crate::calib::solve::ekf::EkfOptions) -> Vec<f64>,
    ) {
        let truth = [0.3, -0.2, 0.05, 0.1];
        let opts = crate::calib::solve::ekf::EkfOptions {
            p0: 1.0,
            q: 0.0,
            r: 1e-6,
            passes: 3,
            ..Default::default()
        };
        for problem in [Linear::new(&truth, 60), Linear::grouped(&truth, 60, 3)] {
            let z = run(&problem, &opts);
            for (a, b) in z.iter().zip(&truth) {
                assert!((a - b).abs() < 1e-4, "{} per: {z:?}", problem.per);
            }
            assert!(problem.report_rmse(&z) < 1e-4);
        }
    }

    /// Linear measurements `y_i = a_i . z_true + noise_i` with residual `a_i . z - y_i`.
    pub struct Linear {
        pub rows: Vec<Vec<f64>>,
        pub y: Vec<f64>,
        /// Rows per measurement.
        pub per: usize,
    }

    impl Linear {
        /// `n` rows of a fixed pseudo-random design for `truth`, exact measurements.
        pub fn new(truth: &[f64], n: usize) -> Self {
            let mut rng = cablecal_model::rng::Rng::new(11);
            let rows: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..truth.len()).map(|_| rng.range(-1.0, 1.0)).collect())
                .collect();
            let y = rows
                .iter()
                .map(|r| r.iter().zip(truth).map(|(a, t)| a * t).sum())
                .collect();
            Linear { rows, y, per: 1 }
        }

        /// As [`Linear::new`], the rows taken `per` at a time as one measurement.
        pub fn grouped(truth: &[f64], n: usize, per: usize) -> Self {
            Linear {
                per,
                ..Linear::new(truth, n)
            }
        }
    }

    impl Sequential for Linear {
        fn dim(&self) -> usize {
            self.rows[0].len()
        }
        fn len(&self) -> usize {
            self.rows.len()
        }
        fn residual(&self, z: &[f64], i: usize) -> f64 {
            self.rows[i].iter().zip(z).map(|(a, b)| a * b).sum::<f64>() - self.y[i]
        }
        fn residual_gradient(&self, z: &[f64], i: usize, grad: &mut [f64]) -> f64 {
            grad.copy_from_slice(&self.rows[i]);
            self.residual(z, i)
        }
        fn rows_per_measurement(&self) -> usize {
            self.per
        }
        fn report_rmse(&self, z: &[f64]) -> f64 {
            let n = self.len() as f64;
            ((0..self.len())
                .map(|i| self.residual(z, i).powi(2))
                .sum::<f64>()
                / n)
                .sqrt()
        }
    }
}

/// Result of a search over an [`Objective`]: the best point, its cost, and the RMSE
/// (square root of the best cost) at the start and after every iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    pub best: Vec<f64>,
    pub best_cost: f64,
    pub history: Vec<f64>,
}

/// Keeps the best point seen by a search and its history.
#[derive(Debug, Clone)]
pub struct Best {
    pub point: Vec<f64>,
    pub cost: f64,
    pub history: Vec<f64>,
}

impl Best {
    /// Starts at the origin of `objective`.
    pub fn at_origin(objective: &impl Objective) -> Self {
        let point = vec![0.0; objective.dim()];
        let cost = objective.cost(&point);
        Best {
            point,
            cost,
            history: vec![cost.sqrt()],
        }
    }

    /// Offers a candidate; returns whether it became the best.
    pub fn offer(&mut self, point: &[f64], cost: f64) -> bool {
        if cost < self.cost {
            self.cost = cost;
            self.point.copy_from_slice(point);
            true
        } else {
            false
        }
    }

    /// Closes an iteration.
    pub fn record(&mut self) {
        self.history.push(self.cost.sqrt());
    }

    pub fn finish(self) -> SearchResult {
        SearchResult {
            best: self.point,
            best_cost: self.cost,
            history: self.history,
        }
    }
}

/// The natural length unit of a search from the origin: `sqrt(f(0) / dim)`. In whitened
/// coordinates the distance to the optimum is at most `sqrt(f(0))`, and a random direction
/// sees about `1/sqrt(dim)` of it.
pub fn natural_unit(objective: &impl Objective) -> f64 {
    let dim = objective.dim().max(1) as f64;
    (objective.cost(&vec![0.0; objective.dim()]).max(0.0) / dim)
        .sqrt()
        .max(1e-9)
}

/// A population spread around the origin: the origin itself, then Gaussian points with
/// standard deviation `spread`, projected onto the feasible set.
pub fn population(
    objective: &impl Objective,
    size: usize,
    spread: f64,
    rng: &mut cablecal_model::rng::Rng,
) -> Vec<Vec<f64>> {
    let dim = objective.dim();
    (0..size)
        .map(|i| {
            if i == 0 {
                vec![0.0; dim]
            } else {
                let p: Vec<f64> = (0..dim).map(|_| spread * rng.normal()).collect();
                objective.project(&p)
            }
        })
        .collect()
}

//! Levenberg–Marquardt with the analytic Jacobian, solved through the SVD of the scaled
//! Jacobian: the damping can be retried without refactorising, and directions whose
//! singular value vanishes (relative to `truncation`) are never stepped along. The SVD
//! comes from the normal equations when the Jacobian is well conditioned (the common case
//! of a calibration; the problem forms them, a tracker's by blocks of points without ever
//! holding the whole Jacobian), else from a QR of the Jacobian itself, evaluated for it.
//!
//! An optional Gaussian prior adds rows `w_j (x_j - centre_j) / scale_j` to the residuals,
//! which makes the fit the maximum a posteriori estimate for a prior standard deviation of
//! `noise / w_j` solver units per parameter.

use super::rows::RowModel;
use super::{Fit, apply};
use crate::calib::normal::Normal;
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
    /// τ: the first damping is `τ s_max²` (of the column-scaled Jacobian). Madsen, Nielsen
    /// and Tingleff advise 1e-6 for a start believed close to the solution and 1e-3 or
    /// more for one far from it; a rejected step doubles the damping (and its factor), so
    /// a too small τ costs a few cheap cost evaluations, a too large one many Jacobians.
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 5000,
            cost_tolerance: 1e-12,
            step_tolerance: 1e-10,
            truncation: 1e-12,
            // A calibration starts at the nominal robot or at a neighbouring fit.
            initial_damping: 1e-6,
        }
    }
}

/// A Gaussian prior on the free parameters: centre (full vector) and per-column weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    pub centre: Vec<f64>,
    pub weight: Vec<f64>,
}

/// A nonlinear least-squares problem as LM sees it: residual rows, and their Jacobian with
/// respect to a number of free directions. Points of the problem are full parameter
/// vectors; a step along the free directions moves one with [`LeastSquares::moved`].
pub trait LeastSquares {
    /// Rows of the residual vector (data and any prior rows).
    fn rows(&self) -> usize;
    /// Free directions: columns of the Jacobian.
    fn columns(&self) -> usize;
    /// Whether there are no data rows to fit (nothing to do).
    fn is_empty(&self) -> bool;
    /// The residuals at `x`.
    fn residuals(&self, x: &[f64], r: &mut [f64]);
    /// The residuals and the Jacobian (`rows × columns`) at `x`.
    fn evaluate(&self, x: &[f64], r: &mut [f64], jac: &mut DMatrix<f64>);
    /// `x` moved by `step` along the free directions.
    fn moved(&self, x: &[f64], step: &[f64]) -> Vec<f64>;
    /// The figure the history records for the residuals `r` that [`LeastSquares::residuals`]
    /// gave at some point (the RMS of the data rows, without prior rows).
    fn progress_of(&self, r: &[f64]) -> f64;

    /// [`LeastSquares::progress_of`] the residuals at `x`.
    fn progress(&self, x: &[f64]) -> f64 {
        let mut r = vec![0.0; self.rows()];
        self.residuals(x, &mut r);
        self.progress_of(&r)
    }

    /// The residuals at `x` and the normal equations of the Jacobian there. The default
    /// forms the Jacobian; a problem with many rows can sum them by blocks instead.
    fn normal_equations(&self, x: &[f64], r: &mut [f64]) -> Normal {
        let mut jac = DMatrix::zeros(self.rows(), self.columns());
        self.evaluate(x, r, &mut jac);
        Normal::of(&jac, r)
    }
}

/// A row model over the columns `cols` in solver units `scale`, with an optional prior.
struct Stacked<'a> {
    model: &'a dyn RowModel,
    cols: &'a [usize],
    scale: &'a [f64],
    prior: Option<&'a Prior>,
}

impl Stacked<'_> {
    fn prior_rows(&self, x: &[f64], r: &mut [f64]) {
        if let Some(p) = self.prior {
            let n = self.model.len();
            for (k, (&c, &s)) in self.cols.iter().zip(self.scale).enumerate() {
                r[n + k] = p.weight[k] * (x[c] - p.centre[c]) / s;
            }
        }
    }
}

impl LeastSquares for Stacked<'_> {
    fn rows(&self) -> usize {
        self.model.len() + self.prior.map_or(0, |_| self.cols.len())
    }

    fn columns(&self) -> usize {
        self.cols.len()
    }

    fn is_empty(&self) -> bool {
        self.model.len() == 0
    }

    fn residuals(&self, x: &[f64], r: &mut [f64]) {
        let n = self.model.len();
        self.model.residuals(x, &mut r[..n]);
        self.prior_rows(x, r);
    }

    fn evaluate(&self, x: &[f64], r: &mut [f64], jac: &mut DMatrix<f64>) {
        let n = self.model.len();
        let mut data_jac = jac.view_mut((0, 0), (n, self.cols.len()));
        self.model
            .jacobian_into(x, self.cols, self.scale, &mut r[..n], &mut data_jac);
        if let Some(p) = self.prior {
            for k in 0..self.cols.len() {
                jac[(n + k, k)] = p.weight[k];
            }
        }
        self.prior_rows(x, r);
    }

    fn normal_equations(&self, x: &[f64], r: &mut [f64]) -> Normal {
        let n = self.model.len();
        let mut ne = self
            .model
            .normal_equations(x, self.cols, self.scale, &mut r[..n]);
        if let Some(p) = self.prior {
            self.prior_rows(x, r);
            for (k, &w) in p.weight.iter().enumerate().take(self.cols.len()) {
                ne.gram[(k, k)] += w * w;
                ne.a_t_r[k] += w * r[n + k];
            }
        }
        ne
    }

    fn moved(&self, x: &[f64], step: &[f64]) -> Vec<f64> {
        apply(x, self.cols, self.scale, step)
    }

    fn progress_of(&self, r: &[f64]) -> f64 {
        self.model.cost_of(r).sqrt()
    }
}

/// Minimises the sum of squared residuals (plus the prior, if any) over the parameters
/// `cols` in solver units `scale`. The history holds the RMS of the data rows only.
pub fn levenberg_marquardt(
    model: &dyn RowModel,
    x0: &[f64],
    cols: &[usize],
    scale: &[f64],
    opts: &LmOptions,
    prior: Option<&Prior>,
) -> Fit {
    let problem = Stacked {
        model,
        cols,
        scale,
        prior,
    };
    minimise(&problem, x0, opts)
}

/// The singular values `s` and right singular vectors `v_t` of the tall matrix `a`, with
/// `uᵀ r` for its left singular vectors `u`, without forming `u`: a Householder QR first
/// (`a = Q R`, `Qᵀ r` applied in place), then the SVD of the small square `R`. Same
/// precision as the SVD of `a` itself, at a fraction of the work for the long thin
/// Jacobians of a calibration. `None` if the SVD fails to converge.
fn thin_svd_solve(
    a: DMatrix<f64>,
    r: &[f64],
) -> Option<(DVector<f64>, DMatrix<f64>, DVector<f64>)> {
    let (rows, cols) = a.shape();
    if rows < cols {
        let svd = a.try_svd(true, true, f64::EPSILON, MAX_SWEEPS)?;
        let u_t_r = svd.u.as_ref()?.transpose() * DVector::from_column_slice(r);
        return Some((u_t_r, svd.v_t?, svd.singular_values));
    }
    let qr = a.qr();
    let mut q_t_r = DVector::from_column_slice(r);
    qr.q_tr_mul(&mut q_t_r);
    let svd = qr.r().try_svd(true, true, f64::EPSILON, MAX_SWEEPS)?;
    let u_t_r = svd.u.as_ref()?.transpose() * q_t_r.rows(0, cols);
    Some((u_t_r, svd.v_t?, svd.singular_values))
}

/// Iterations an SVD or eigen-decomposition may take before it counts as not converging
/// (a Jacobian with non-finite entries never does; a sound one needs a few dozen).
const MAX_SWEEPS: usize = 10_000;

/// The smallest ratio of squared singular values (smallest over largest) for which the
/// normal equations are trusted: their eigenvalues then keep at least six significant
/// digits (the rounding error of an eigenvalue is about `ε s_max²`), and the iteration
/// corrects what a slightly inexact step leaves, since residuals and gradient are exact.
const NORMAL_EQUATIONS_MIN_RATIO: f64 = 1e-10;

/// What [`thin_svd_solve`] returns for the column-scaled Jacobian `a` (columns divided by
/// their norms, which come back too), from its normal equations `ne` instead of a QR: the
/// eigenvectors of `aᵀa` are the right singular vectors and its eigenvalues the squared
/// singular values, and `uᵢᵀ r = vᵢᵀ aᵀ r / sᵢ`. Forming `aᵀa` is a blocked matrix product,
/// several times cheaper than Householder QR of a long Jacobian. `a` has at least as many
/// rows as columns; `None` when it is too ill-conditioned for this
/// ([`NORMAL_EQUATIONS_MIN_RATIO`]), and the caller falls back to the QR.
fn normal_svd_of(ne: Normal) -> Option<SvdSolve> {
    let Normal {
        mut gram,
        mut a_t_r,
    } = ne;
    let columns = gram.ncols();
    if columns == 0 {
        return None;
    }
    let norms: Vec<f64> = (0..columns)
        .map(|k| gram[(k, k)].sqrt().max(f64::MIN_POSITIVE))
        .collect();
    for (i, &di) in norms.iter().enumerate() {
        a_t_r[i] /= di;
        for (j, &dj) in norms.iter().enumerate() {
            gram[(i, j)] /= di * dj;
        }
    }
    let eig = gram.try_symmetric_eigen(f64::EPSILON, MAX_SWEEPS)?;
    let (top, low) = (eig.eigenvalues.max(), eig.eigenvalues.min());
    if !(top > 0.0 && low >= NORMAL_EQUATIONS_MIN_RATIO * top) {
        return None;
    }
    let s = eig.eigenvalues.map(f64::sqrt);
    let v_t = eig.eigenvectors.transpose();
    let mut u_t_r = &v_t * a_t_r;
    for (g, &si) in u_t_r.iter_mut().zip(s.iter()) {
        *g /= si;
    }
    Some((u_t_r, v_t, s, norms))
}

/// `uᵀ r`, `vᵀ`, the singular values and the column norms the matrix was scaled by.
type SvdSolve = (DVector<f64>, DMatrix<f64>, DVector<f64>, Vec<f64>);

/// The norm of every column, kept off zero.
fn column_norms(a: &DMatrix<f64>) -> Vec<f64> {
    a.column_iter()
        .map(|c| c.norm().max(f64::MIN_POSITIVE))
        .collect()
}

/// The SVD of the column-scaled Jacobian at the current point, from which the step for any
/// damping follows without refactorising.
struct Factored {
    u_t_r: DVector<f64>,
    v_t: DMatrix<f64>,
    s: DVector<f64>,
    /// Column norms: they make the damping scale-invariant (Marquardt's choice of D).
    norms: Vec<f64>,
    smax: f64,
}

impl Factored {
    /// From the normal equations, or `None` when they cannot be trusted (see
    /// [`normal_svd_of`]) or the Jacobian is zero.
    fn from_normal(ne: Normal) -> Option<Factored> {
        Factored::from(normal_svd_of(ne)?)
    }

    /// From a QR of the Jacobian itself; `None` when it is zero.
    fn from_jacobian(jac: &DMatrix<f64>, r: &[f64]) -> Option<Factored> {
        let norms = column_norms(jac);
        let mut scaled = jac.clone();
        for (mut c, &d) in scaled.column_iter_mut().zip(&norms) {
            c /= d;
        }
        let (u_t_r, v_t, s) = thin_svd_solve(scaled, r)?;
        Factored::from((u_t_r, v_t, s, norms))
    }

    fn from((u_t_r, v_t, s, norms): SvdSolve) -> Option<Factored> {
        let smax = s.max();
        if smax <= 0.0 {
            return None;
        }
        Some(Factored {
            u_t_r,
            v_t,
            s,
            norms,
            smax,
        })
    }

    /// The damped step for `lambda` and the decrease of the cost the linear model predicts.
    fn step(&self, lambda: f64, truncation: f64) -> (DVector<f64>, f64) {
        let (s, g) = (&self.s, &self.u_t_r);
        let mut coef = DVector::zeros(s.len());
        let mut predicted = 0.0;
        for i in 0..s.len() {
            if s[i] > truncation * self.smax {
                coef[i] = -s[i] * g[i] / (s[i] * s[i] + lambda);
                // Decrease of the linear model: -(2 s g c + s^2 c^2).
                predicted -= 2.0 * s[i] * g[i] * coef[i] + s[i] * s[i] * coef[i] * coef[i];
            }
        }
        let mut step = self.v_t.transpose() * coef;
        for (v, &d) in step.iter_mut().zip(&self.norms) {
            *v /= d;
        }
        (step, predicted)
    }
}

/// Where the iteration stands.
struct Iterate {
    x: Vec<f64>,
    r: Vec<f64>,
    /// The normal equations at `x`, until a factorisation takes them.
    normal: Option<Normal>,
    cost: f64,
    /// Damping; negative until the first factorisation sets it.
    lambda: f64,
    nu: f64,
    history: Vec<f64>,
}

/// What one outer iteration ended with.
enum Stepped {
    /// A step was taken and the iteration goes on.
    Accepted,
    /// A step was taken and it was small enough to stop.
    Converged,
    /// No damping gives a lower cost.
    Stuck,
}

impl Iterate {
    /// The residuals, cost and normal equations at `x`.
    fn refresh<P: LeastSquares>(&mut self, p: &P) {
        self.normal = Some(p.normal_equations(&self.x, &mut self.r));
        self.cost = self.r.iter().map(|v| v * v).sum();
    }

    /// The factorisation at `x`: from the normal equations where they can be trusted, else
    /// from a QR of the Jacobian, evaluated for it.
    fn factor<P: LeastSquares>(&mut self, p: &P) -> Option<Factored> {
        let tall = p.rows() >= p.columns();
        if let Some(f) = self
            .normal
            .take()
            .filter(|_| tall)
            .and_then(Factored::from_normal)
        {
            return Some(f);
        }
        let mut jac = DMatrix::zeros(p.rows(), p.columns());
        p.evaluate(&self.x, &mut self.r, &mut jac);
        Factored::from_jacobian(&jac, &self.r)
    }

    /// Tries ever more damped steps until one lowers the cost, or none can. The Jacobian
    /// at an accepted point is evaluated only when the iteration goes on from it.
    fn advance<P: LeastSquares>(&mut self, p: &P, f: &Factored, opts: &LmOptions) -> Stepped {
        let smax = f.smax;
        if self.lambda < 0.0 {
            self.lambda = opts.initial_damping * smax * smax;
        }
        let mut trial_r = vec![0.0; self.r.len()];
        loop {
            let (step, predicted) = f.step(self.lambda, opts.truncation);
            let trial = p.moved(&self.x, step.as_slice());
            p.residuals(&trial, &mut trial_r);
            let trial_cost: f64 = trial_r.iter().map(|v| v * v).sum();
            if trial_cost.is_finite() && trial_cost < self.cost {
                let gain = (self.cost - trial_cost) / self.cost.max(f64::MIN_POSITIVE);
                let rho = (self.cost - trial_cost) / predicted.max(f64::MIN_POSITIVE);
                self.x = trial;
                // Nielsen's update: shrink the damping more after a step the model predicted well.
                self.lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                self.lambda = self.lambda.max(1e-15 * smax * smax);
                self.nu = 2.0;
                self.history.push(p.progress_of(&trial_r));
                if gain < opts.cost_tolerance || step.norm() < opts.step_tolerance {
                    return Stepped::Converged;
                }
                self.refresh(p);
                return Stepped::Accepted;
            }
            self.lambda *= self.nu;
            self.nu *= 2.0;
            if self.lambda > 1e12 * smax * smax || step.norm() < opts.step_tolerance {
                return Stepped::Stuck;
            }
        }
    }
}

/// Levenberg–Marquardt on any least-squares problem, from `x0`.
pub fn minimise<P: LeastSquares>(p: &P, x0: &[f64], opts: &LmOptions) -> Fit {
    let history = vec![p.progress(x0)];
    let fit = |x: Vec<f64>, iterations: usize, history: Vec<f64>| Fit {
        x,
        iterations,
        history,
        correction: None,
        prior: None,
    };
    if p.columns() == 0 || p.is_empty() {
        return fit(x0.to_vec(), 0, history);
    }
    let mut it = Iterate {
        x: x0.to_vec(),
        r: vec![0.0; p.rows()],
        normal: None,
        cost: 0.0,
        lambda: -1.0,
        nu: 2.0,
        history,
    };
    it.refresh(p);
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        iterations += 1;
        let Some(f) = it.factor(p) else {
            break;
        };
        match it.advance(p, &f, opts) {
            Stepped::Accepted => {}
            Stepped::Converged | Stepped::Stuck => break,
        }
    }
    fit(it.x, iterations, it.history)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`normal_svd_of`] for a Jacobian, `None` when it is not tall.
    fn normal_svd_solve(a: &DMatrix<f64>, r: &[f64]) -> Option<SvdSolve> {
        (a.nrows() >= a.ncols())
            .then(|| normal_svd_of(Normal::of(a, r)))
            .flatten()
    }

    impl Factored {
        /// As LM factors a Jacobian: from its normal equations, else from its QR.
        fn new(jac: &DMatrix<f64>, r: &[f64]) -> Option<Factored> {
            match normal_svd_solve(jac, r) {
                Some(f) => Factored::from(f),
                None => Factored::from_jacobian(jac, r),
            }
        }
    }

    /// `r = A x - b` over all coordinates of `x`.
    struct Linear {
        a: DMatrix<f64>,
        b: DVector<f64>,
    }

    impl LeastSquares for Linear {
        fn rows(&self) -> usize {
            self.a.nrows()
        }
        fn columns(&self) -> usize {
            self.a.ncols()
        }
        fn is_empty(&self) -> bool {
            self.a.nrows() == 0
        }
        fn residuals(&self, x: &[f64], r: &mut [f64]) {
            let v = &self.a * DVector::from_column_slice(x) - &self.b;
            r.copy_from_slice(v.as_slice());
        }
        fn evaluate(&self, x: &[f64], r: &mut [f64], jac: &mut DMatrix<f64>) {
            self.residuals(x, r);
            jac.copy_from(&self.a);
        }
        fn moved(&self, x: &[f64], step: &[f64]) -> Vec<f64> {
            x.iter().zip(step).map(|(a, b)| a + b).collect()
        }
        fn progress_of(&self, r: &[f64]) -> f64 {
            (r.iter().map(|v| v * v).sum::<f64>() / self.rows() as f64).sqrt()
        }
    }

    /// Rosenbrock's function as least squares: `r = (10 (y - x²), 1 - x)`.
    struct Rosenbrock;

    impl LeastSquares for Rosenbrock {
        fn rows(&self) -> usize {
            2
        }
        fn columns(&self) -> usize {
            2
        }
        fn is_empty(&self) -> bool {
            false
        }
        fn residuals(&self, x: &[f64], r: &mut [f64]) {
            r[0] = 10.0 * (x[1] - x[0] * x[0]);
            r[1] = 1.0 - x[0];
        }
        fn evaluate(&self, x: &[f64], r: &mut [f64], jac: &mut DMatrix<f64>) {
            self.residuals(x, r);
            jac[(0, 0)] = -20.0 * x[0];
            jac[(0, 1)] = 10.0;
            jac[(1, 0)] = -1.0;
            jac[(1, 1)] = 0.0;
        }
        fn moved(&self, x: &[f64], step: &[f64]) -> Vec<f64> {
            vec![x[0] + step[0], x[1] + step[1]]
        }
        fn progress_of(&self, r: &[f64]) -> f64 {
            r.iter().map(|v| v * v).sum::<f64>().sqrt()
        }
    }

    #[test]
    fn a_linear_problem_is_solved_to_its_least_squares_solution() {
        let a = DMatrix::from_row_slice(
            5,
            3,
            &[
                1.0, 0.5, -2.0, 0.0, 3.0, 1.0, 2.0, -1.0, 0.5, 1.5, 1.0, 1.0, -0.5, 2.0, 4.0,
            ],
        );
        let b = DVector::from_column_slice(&[1.0, -2.0, 0.5, 3.0, 1.0]);
        let exact = (a.transpose() * &a)
            .lu()
            .solve(&(a.transpose() * &b))
            .unwrap();
        let fit = minimise(&Linear { a, b }, &[10.0, -10.0, 5.0], &LmOptions::default());
        for (x, e) in fit.x.iter().zip(exact.iter()) {
            assert!((x - e).abs() < 1e-9, "{x} vs {e}");
        }
        assert!(
            fit.history.windows(2).all(|w| w[1] <= w[0]),
            "monotone: {:?}",
            fit.history
        );
    }

    #[test]
    fn rosenbrock_is_solved_from_the_classic_start() {
        let fit = minimise(&Rosenbrock, &[-1.2, 1.0], &LmOptions::default());
        assert!(
            (fit.x[0] - 1.0).abs() < 1e-8 && (fit.x[1] - 1.0).abs() < 1e-8,
            "{:?}",
            fit.x
        );
        assert!(fit.iterations < 100, "{} iterations", fit.iterations);
    }

    #[test]
    fn no_free_direction_returns_the_start_unchanged() {
        let a = DMatrix::zeros(3, 0);
        let b = DVector::from_column_slice(&[1.0, 2.0, 3.0]);
        let fit = minimise(&Linear { a, b }, &[], &LmOptions::default());
        assert_eq!(fit.iterations, 0);
        assert_eq!(fit.history.len(), 1);
    }

    /// A tall matrix of seeded normal entries whose last column is moved to column 0
    /// plus `eps` times itself: the smaller `eps`, the worse the conditioning.
    fn tall(rows: usize, cols: usize, eps: f64) -> DMatrix<f64> {
        let mut rng = cablecal_model::rng::Rng::new(3);
        let mut a = DMatrix::from_fn(rows, cols, |_, j| rng.normal() * (1.0 + j as f64));
        let near = a.column(0) + a.column(cols - 1) * eps;
        a.set_column(cols - 1, &near);
        a
    }

    #[test]
    fn the_normal_equations_give_the_qr_steps_when_well_conditioned() {
        let a = tall(40, 5, 1.0);
        let r: Vec<f64> = (0..40).map(|i| (i as f64 * 0.9).cos()).collect();
        let fast = Factored::new(&a, &r).unwrap();
        let norms = column_norms(&a);
        let mut scaled = a.clone();
        for (mut c, &d) in scaled.column_iter_mut().zip(&norms) {
            c /= d;
        }
        let (u_t_r, v_t, s) = thin_svd_solve(scaled, &r).unwrap();
        let slow = Factored {
            smax: s.max(),
            u_t_r,
            v_t,
            s,
            norms,
        };
        for lambda in [1e-6, 1e-2, 1.0] {
            let (a_step, a_pred) = fast.step(lambda, 1e-12);
            let (b_step, b_pred) = slow.step(lambda, 1e-12);
            assert!(
                (a_step - &b_step).norm() < 1e-10 * b_step.norm(),
                "{lambda}"
            );
            assert!((a_pred - b_pred).abs() < 1e-10 * b_pred.abs(), "{lambda}");
        }
    }

    #[test]
    fn an_ill_conditioned_jacobian_is_left_to_the_qr() {
        let r = vec![1.0; 40];
        assert!(normal_svd_solve(&tall(40, 5, 1.0), &r).is_some());
        // A singular value ratio near 1e-7: its square is below the trusted 1e-10.
        assert!(normal_svd_solve(&tall(40, 5, 1e-7), &r).is_none());
        assert!(Factored::new(&tall(40, 5, 1e-7), &r).is_some());
        assert!(normal_svd_solve(&DMatrix::zeros(3, 5), &[0.0; 3]).is_none());
    }

    #[test]
    fn a_non_finite_jacobian_stops_the_iteration_instead_of_hanging() {
        let r = vec![1.0; 6];
        let mut a = tall(6, 3, 1.0);
        a[(2, 1)] = f64::NAN;
        assert!(Factored::new(&a, &r).is_none());
        let b = DVector::from_column_slice(&r);
        let fit = minimise(&Linear { a, b }, &[0.0; 3], &LmOptions::default());
        assert!(fit.iterations <= 1, "{} iterations", fit.iterations);
    }

    #[test]
    fn a_rank_deficient_problem_holds_the_direction_it_cannot_see() {
        // Columns 0 and 1 are identical: only their sum is determined; the minimum-norm
        // step keeps their difference where it started.
        let a = DMatrix::from_row_slice(3, 2, &[1.0, 1.0, 2.0, 2.0, -1.0, -1.0]);
        let b = DVector::from_column_slice(&[2.0, 4.0, -2.0]);
        let fit = minimise(&Linear { a, b }, &[0.5, -0.5], &LmOptions::default());
        assert!((fit.x[0] + fit.x[1] - 2.0).abs() < 1e-9, "{:?}", fit.x);
        assert!((fit.x[0] - fit.x[1] - 1.0).abs() < 1e-9, "{:?}", fit.x);
    }
}

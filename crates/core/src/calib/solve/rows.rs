//! What every identification method sees of a calibration problem: residual rows of a
//! data set as functions of a full parameter vector, grouped by point, with their
//! derivatives. The methods are written against this trait alone; the calibration's
//! measurement models implement it beside themselves, so no method knows which
//! measurement made its rows, what a parameter means or in which unit it is kept beyond
//! the scales it is handed.

use crate::calib::normal::Normal;
use nalgebra::{DMatrix, DMatrixViewMut, Vector3};

/// Residual rows over a parameter vector of [`RowModel::parameters`] entries: `rows()`
/// consecutive rows per point (at most six), [`RowModel::len`] in all. Rows are in the
/// unit the method reports convergence in (millimetres or their equivalents).
pub trait RowModel: std::fmt::Debug + Sync {
    /// Number of residual rows.
    fn len(&self) -> usize;
    /// Whether there are no rows.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Residual rows per point.
    fn rows(&self) -> usize;
    /// Entries of the full parameter vector.
    fn parameters(&self) -> usize;
    /// The input of point `i` a learned correction is a function of (its joint angles).
    fn point_input(&self, i: usize) -> &[f64];
    /// Internal units per SI unit of each parameter `cols` (1000 for a millimetre).
    fn si_units(&self, cols: &[usize]) -> Vec<f64>;

    /// All rows at `x` into `out`.
    fn residuals(&self, x: &[f64], out: &mut [f64]);
    /// Rows `idx` at `x` into `out`.
    fn residuals_of(&self, x: &[f64], idx: &[usize], out: &mut [f64]);
    /// Row `i` at `x`.
    fn residual_at(&self, x: &[f64], i: usize) -> f64;
    /// Row `i` at `x` and its gradient with respect to every parameter.
    fn gradient(&self, x: &[f64], i: usize, grad: &mut [f64]) -> f64;
    /// The rows of point `i` and their gradients: `grad[j][r]` is row `r`'s derivative
    /// with respect to parameter `j`.
    fn point_gradient(&self, x: &[f64], i: usize, grad: &mut [[f64; 6]]) -> [f64; 6];
    /// Mean squared row at `x`.
    fn cost(&self, x: &[f64]) -> f64;
    /// [`RowModel::cost`] of rows `r` that [`RowModel::residuals`] gave.
    fn cost_of(&self, r: &[f64]) -> f64;
    /// The rows at `x` and their Jacobian over `cols`, column `k` times `scale[k]`, into
    /// the first [`RowModel::len`] rows of `jac`.
    fn jacobian_into(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
        jac: &mut DMatrixViewMut<'_, f64>,
    );
    /// The rows at `x` and the normal equations of [`RowModel::jacobian_into`]'s Jacobian.
    fn normal_equations(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
    ) -> Normal;
    /// With a position correction `extra(input)` added to every point's prediction: how
    /// each row changes with a position error of its point, and the rows.
    fn directions_with(
        &self,
        x: &[f64],
        extra: &dyn Fn(&[f64]) -> Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<f64>);

    /// As [`RowModel::jacobian_into`], into `jac` resized to `len() × cols.len()`.
    fn jacobian(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
        jac: &mut DMatrix<f64>,
    ) {
        let n = self.len();
        if jac.nrows() != n || jac.ncols() != cols.len() {
            *jac = DMatrix::zeros(n, cols.len());
        }
        self.jacobian_into(x, cols, scale, residuals, &mut jac.as_view_mut());
    }
}

//! What a measurement kind is to the model: its rows per point, what it needs of one
//! parameter vector, and each point's rows, gradient and position directions over the
//! arm. One implementation per kind ([`super::cable`], [`super::tracker`]); the model
//! writes every loop over points once, for any of them.

use super::arm::{Arm, ArmAt};
use nalgebra::Vector3;

/// The rows of one point (the first [`Observation::rows`] are used), or one parameter's
/// column of them.
pub(super) type Rows = [f64; 6];

/// One measurement kind.
pub(super) trait Observation: Sync {
    /// What the kind computes once per parameter vector (its frames, anchors, gain).
    type At: Sync;

    /// Residual rows per point.
    fn rows(&self) -> usize;

    /// The kind's quantities at `x`.
    fn at(&self, arm: &Arm<'_>, x: &[f64]) -> Self::At;

    /// Point `i`'s rows at `x`.
    fn point_rows(&self, p: &PointAt<'_, '_, Self::At>) -> Rows;

    /// Point `i`'s rows with `extra` added to its modelled position (base frame), and how
    /// each row changes with that position.
    fn point_directions(&self, p: &PointAt<'_, '_, Self::At>, extra: Vector3<f64>) -> (Rows, Dirs);

    /// Point `i`'s rows and every parameter's column of them in `grad`.
    fn point_gradient(&self, p: &PointAt<'_, '_, Self::At>, grad: &mut [Rows]) -> Rows;

    /// Row `row` of point `i` and its gradient in `grad` (one entry per parameter). The
    /// default takes it from [`Observation::point_gradient`]; a kind of one row per point
    /// gives it directly, without the columns of rows it does not have.
    fn row_gradient(&self, p: &PointAt<'_, '_, Self::At>, row: usize, grad: &mut [f64]) -> f64 {
        let mut all = vec![[0.0; 6]; grad.len()];
        let rows = self.point_gradient(p, &mut all);
        for (g, a) in grad.iter_mut().zip(&all) {
            *g = a[row];
        }
        rows[row]
    }

    /// Divides point `i`'s rows by their weights, back to mm (positions) and radians
    /// (orientations); rows that carry no weight stay as they are.
    fn unweight(&self, _i: usize, _rows: &mut [f64]) {}

    /// Whether the normal equations are summed over blocks of points, never holding the
    /// whole Jacobian (kinds with several rows per point), rather than formed from it.
    fn normals_by_blocks(&self) -> bool {
        false
    }
}

/// How each row of a point changes with a position error of the point.
pub(super) type Dirs = [Vector3<f64>; 6];

/// One point at one parameter vector: what every kind's rows are computed from.
pub(super) struct PointAt<'m, 'a, A> {
    pub(super) arm: &'m Arm<'a>,
    pub(super) e: &'m ArmAt,
    pub(super) at: &'m A,
    pub(super) x: &'m [f64],
    pub(super) i: usize,
}

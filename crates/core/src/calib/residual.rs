//! The measurement models and their analytic Jacobian. A model is the arm ([`arm`]: the
//! flange at each point's joints, with their errors) seen through one measurement kind,
//! an [`observation::Observation`]: the cable length ([`cable`]), or a tracker's point
//! or pose ([`tracker`]). Every model is a vector of residual rows, [`Measurement::rows`]
//! per point, in millimetres (or millimetre equivalents): the identification methods see
//! rows (through [`RowModel`]) and never which measurement made them.
//!
//! A joint error enters only through its joint's angle, so its Jacobian column is the θ
//! column of that joint times the error's regressor (lever arm, sin q or cos q).

mod arm;
mod cable;
mod observation;
mod tracker;

use super::normal::Normal;
use super::params::{Layout, Measurement, ReadingKind};
use super::solve::rows::RowModel;
use arm::{Arm, ArmAt};
use cable::Cable;
use cablecal_model::kinematics::{LINK_PARAMS, Link, MAX_LINKS, tool_point_with_derivatives_trig};
use cablecal_model::point::Point;
use nalgebra::{DMatrix, DMatrixViewMut, Vector3};
use observation::{Observation, PointAt, Rows};
use tracker::Tracker;

pub use tracker::MAX_WEIGHT_OVER_MEDIAN;

/// The measurement kind of a model: the one place the kinds are listed.
#[derive(Debug, Clone)]
enum Kind {
    Cable(Cable),
    Tracker(Tracker),
}

impl Kind {
    /// The observation of a layout's readings: a length from a fixed point is the cable's,
    /// a position (and turn) in an instrument's frame the tracker's.
    fn of(layout: &Layout, points: &[Point]) -> Kind {
        let m = layout.measurement();
        match m.reading() {
            ReadingKind::Length => Kind::Cable(Cable),
            ReadingKind::Position | ReadingKind::PositionAndTurn => {
                Kind::Tracker(Tracker::new(layout, points, m.rows()))
            }
        }
    }
}

/// Runs `$body` with `$o` bound to the model's observation, whatever its kind.
macro_rules! with_kind {
    ($model:expr, $o:ident => $body:expr) => {
        match &$model.kind {
            Kind::Cable($o) => $body,
            Kind::Tracker($o) => $body,
        }
    };
}

/// Residual rows of a dataset under a parameter layout.
#[derive(Debug, Clone)]
pub struct MeasurementModel<'a> {
    pub layout: &'a Layout,
    pub points: &'a [Point],
    arm: Arm<'a>,
    kind: Kind,
}

/// Points above which normal equations by blocks are summed from two halves: a block of
/// at most this many points keeps its part of the Jacobian (a few hundred rows) in cache.
const NORMAL_BLOCK_POINTS: usize = 64;

/// The sum of squares of one point's rows.
fn square_sum(rows: &[f64]) -> f64 {
    rows.iter().map(|v| v * v).sum()
}

/// The columns of a Jacobian: parameter indices and their solver scales.
struct ColumnsOf<'a> {
    cols: &'a [usize],
    scale: &'a [f64],
}

/// The arm's and the observation's quantities at one parameter vector.
struct Eval<'x, A> {
    e: ArmAt,
    at: A,
    x: &'x [f64],
}

impl<'a> MeasurementModel<'a> {
    pub fn new(layout: &'a Layout, points: &'a [Point]) -> Self {
        Self::with_anchoring(layout, points, Vec::new())
    }

    /// The xyz-anchored variant: positions are the recorded x, y, z plus the change of the
    /// flange position between the `controller`'s links (which computed x, y, z) and the
    /// current parameters. Points without x, y, z are refused by the caller before this
    /// is built.
    pub fn anchored(layout: &'a Layout, points: &'a [Point], controller: &[Link]) -> Self {
        Self::with_anchoring(layout, points, Arm::anchoring(points, controller))
    }

    fn with_anchoring(
        layout: &'a Layout,
        points: &'a [Point],
        anchoring: Vec<Vector3<f64>>,
    ) -> Self {
        MeasurementModel {
            layout,
            points,
            arm: Arm::new(layout, points, anchoring),
            kind: Kind::of(layout, points),
        }
    }

    /// The measurement of this model.
    pub fn measurement(&self) -> Measurement {
        self.layout.measurement()
    }

    /// Divides every row by its weight, so positions are in mm and orientations in
    /// radians (the form [`crate::calib::metrics::Metrics::of_rows`] reads); rows without
    /// weights (a cable's) are left as they are.
    pub fn unweighted(&self, rows: &mut [f64]) {
        let m = self.rows();
        with_kind!(self, o => {
            for (i, chunk) in rows.chunks_mut(m).enumerate() {
                o.unweight(i, chunk);
            }
        })
    }

    fn eval<'x, O: Observation>(&self, o: &O, x: &'x [f64]) -> Eval<'x, O::At> {
        Eval {
            e: self.arm.at(x),
            at: o.at(&self.arm, x),
            x,
        }
    }

    fn point<'m, A>(&'m self, v: &'m Eval<'m, A>, i: usize) -> PointAt<'m, 'a, A> {
        PointAt {
            arm: &self.arm,
            e: &v.e,
            at: &v.at,
            x: v.x,
            i,
        }
    }

    /// Residuals (mm) when a position correction `extra(q)` is added to every flange point
    /// (the RBF method's learned error model).
    pub fn residuals_with(
        &self,
        x: &[f64],
        extra: &dyn Fn(&[f64]) -> Vector3<f64>,
        out: &mut [f64],
    ) {
        let (_, res) = self.directions_with(x, extra);
        out.copy_from_slice(&res);
    }

    /// Residual vector as a new allocation.
    pub fn residual_vec(&self, x: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; self.len()];
        self.residuals(x, &mut r);
        r
    }

    /// The normal equations of the rows of the points from `first` on that `residuals`
    /// has room for: halves of more than [`NORMAL_BLOCK_POINTS`] points in parallel, then
    /// their sum.
    fn normal_by_blocks<O: Observation>(
        &self,
        o: &O,
        v: &Eval<'_, O::At>,
        first: usize,
        block: &ColumnsOf<'_>,
        residuals: &mut [f64],
    ) -> Normal {
        let m = o.rows();
        let count = residuals.len() / m;
        if count > NORMAL_BLOCK_POINTS {
            let half = count / 2;
            let (r1, r2) = residuals.split_at_mut(half * m);
            let (a, b) = rayon::join(
                || self.normal_by_blocks(o, v, first, block, r1),
                || self.normal_by_blocks(o, v, first + half, block, r2),
            );
            return a + &b;
        }
        let (rows, k) = (residuals.len(), block.cols.len());
        let mut jac = DMatrix::zeros(rows, k + 1);
        self.fill(o, v, first, block, residuals, &mut jac.columns_mut(0, k));
        jac.column_mut(k).copy_from_slice(residuals);
        Normal::of_augmented(&jac)
    }

    /// The rows of the points from `first` on that `jac` (and `residuals`) has room for,
    /// one after the other, and their Jacobian columns.
    fn fill<O: Observation>(
        &self,
        o: &O,
        v: &Eval<'_, O::At>,
        first: usize,
        block: &ColumnsOf<'_>,
        residuals: &mut [f64],
        jac: &mut DMatrixViewMut<'_, f64>,
    ) {
        let m = o.rows();
        if m == 1 {
            return self.fill_rows(o, v, first, block, residuals, jac);
        }
        let mut grad = vec![[0.0; 6]; self.layout.len()];
        for i in 0..residuals.len() / m {
            let rows = o.point_gradient(&self.point(v, first + i), &mut grad);
            residuals[m * i..m * (i + 1)].copy_from_slice(&rows[..m]);
            for (k, (&c, &s)) in block.cols.iter().zip(block.scale).enumerate() {
                for r in 0..m {
                    jac[(m * i + r, k)] = grad[c][r] * s;
                }
            }
        }
    }

    /// As [`MeasurementModel::fill`] for a kind of one row per point, row by row.
    fn fill_rows<O: Observation>(
        &self,
        o: &O,
        v: &Eval<'_, O::At>,
        first: usize,
        block: &ColumnsOf<'_>,
        residuals: &mut [f64],
        jac: &mut DMatrixViewMut<'_, f64>,
    ) {
        let mut row = vec![0.0; self.layout.len()];
        for (i, r) in residuals.iter_mut().enumerate() {
            *r = o.row_gradient(&self.point(v, first + i), 0, &mut row);
            for (k, (&c, &s)) in block.cols.iter().zip(block.scale).enumerate() {
                jac[(i, k)] = row[c] * s;
            }
        }
    }

    /// The tool point of point `i` (base frame, mm) and its derivative with respect to
    /// the parameters `cols`, each column times `scale[k]` (3 x cols.len()). Only the arm
    /// and the tool move the point: every other column is zero.
    pub fn position_jacobian(
        &self,
        x: &[f64],
        i: usize,
        cols: &[usize],
        scale: &[f64],
    ) -> (Vector3<f64>, DMatrix<f64>) {
        let layout = self.layout;
        let e = self.arm.at(x);
        let trig = self.arm.link_angle_trig(&e, i);
        let mut d_point = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
        let (pos, pose) =
            tool_point_with_derivatives_trig(e.links(), &trig[..e.n_links], &e.tool, &mut d_point);
        let mut out = DMatrix::zeros(3, cols.len());
        for axis in 0..3 {
            let mut grad = vec![0.0; layout.len()];
            for l in 0..e.n_links {
                for k in 0..LINK_PARAMS {
                    grad[layout.link_param(l, k)] = d_point[LINK_PARAMS * l + k][axis];
                }
            }
            for k in 0..3 {
                grad[layout.tool_index() + k] = pose.rotation[(axis, k)];
            }
            self.arm.joint_error_gradient(i, &mut grad);
            for (c, (&j, &s)) in cols.iter().zip(scale).enumerate() {
                out[(axis, c)] = grad[j] * s;
            }
        }
        (pos + self.arm.correction(i), out)
    }
}

impl RowModel for MeasurementModel<'_> {
    fn parameters(&self) -> usize {
        self.layout.len()
    }

    fn point_input(&self, i: usize) -> &[f64] {
        &self.points[i].q
    }

    fn si_units(&self, cols: &[usize]) -> Vec<f64> {
        self.layout.si_scale(cols)
    }

    /// Residual rows per point.
    fn rows(&self) -> usize {
        with_kind!(self, o => o.rows())
    }

    /// Number of residual rows.
    fn len(&self) -> usize {
        self.points.len() * self.rows()
    }

    /// Residual rows (model minus measurement, mm) into `out`.
    fn residuals(&self, x: &[f64], out: &mut [f64]) {
        with_kind!(self, o => {
            let v = self.eval(o, x);
            let m = o.rows();
            for (i, chunk) in out.chunks_mut(m).enumerate().take(self.points.len()) {
                chunk.copy_from_slice(&o.point_rows(&self.point(&v, i))[..m]);
            }
        })
    }

    /// Residual row `i` (mm).
    fn residual_at(&self, x: &[f64], i: usize) -> f64 {
        let mut out = [0.0];
        self.residuals_of(x, &[i], &mut out);
        out[0]
    }

    /// Residual rows `idx` (mm) into `out`. A point's rows next to each other in `idx` are
    /// computed together.
    fn residuals_of(&self, x: &[f64], idx: &[usize], out: &mut [f64]) {
        with_kind!(self, o => {
            let v = self.eval(o, x);
            let m = o.rows();
            let mut last: Option<(usize, Rows)> = None;
            for (&i, r) in idx.iter().zip(out.iter_mut()) {
                let rows = match last {
                    Some((point, rows)) if point == i / m => rows,
                    _ => o.point_rows(&self.point(&v, i / m)),
                };
                *r = rows[i % m];
                last = Some((i / m, rows));
            }
        })
    }

    /// The residual rows of point `i` (the first [`MeasurementModel::rows`] entries) and
    /// their gradients: `grad[j][r]` is row `r`'s derivative with respect to parameter `j`.
    fn point_gradient(&self, x: &[f64], i: usize, grad: &mut [[f64; 6]]) -> [f64; 6] {
        with_kind!(self, o => o.point_gradient(&self.point(&self.eval(o, x), i), grad))
    }

    /// Residual row `i` and its gradient with respect to every parameter.
    fn gradient(&self, x: &[f64], i: usize, grad: &mut [f64]) -> f64 {
        let m = self.rows();
        with_kind!(self, o => o.row_gradient(&self.point(&self.eval(o, x), i / m), i % m, grad))
    }

    /// How each residual row changes with a position error of its point (base frame):
    /// for a cable the unit vector from the anchor to the attachment times the gain, for a
    /// tracker the row of the setup rotation (zero for orientation rows); and the rows, at
    /// `x` with `extra`.
    fn directions_with(
        &self,
        x: &[f64],
        extra: &dyn Fn(&[f64]) -> Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<f64>) {
        let mut dirs = Vec::with_capacity(self.len());
        let mut res = Vec::with_capacity(self.len());
        with_kind!(self, o => {
            let v = self.eval(o, x);
            let m = o.rows();
            for (i, p) in self.points.iter().enumerate() {
                let (rows, d) = o.point_directions(&self.point(&v, i), extra(&p.q));
                dirs.extend_from_slice(&d[..m]);
                res.extend_from_slice(&rows[..m]);
            }
        });
        (dirs, res)
    }

    /// Mean squared residual row (the paper's objective, equation 5), mm².
    fn cost(&self, x: &[f64]) -> f64 {
        if self.points.is_empty() {
            return 0.0;
        }
        let sum: f64 = with_kind!(self, o => {
            let v = self.eval(o, x);
            let m = o.rows();
            (0..self.points.len())
                .map(|i| square_sum(&o.point_rows(&self.point(&v, i))[..m]))
                .sum()
        });
        sum / self.len() as f64
    }

    /// [`MeasurementModel::cost`] from the residual rows `r` of [`MeasurementModel::residuals`]
    /// at some point, summed point by point.
    fn cost_of(&self, r: &[f64]) -> f64 {
        if self.points.is_empty() {
            return 0.0;
        }
        let sum: f64 = r[..self.len()].chunks(self.rows()).map(square_sum).sum();
        sum / self.len() as f64
    }

    /// The residuals and the Jacobian over the parameters `cols` (full-vector indices),
    /// each column times `scale[k]`, into the first `N` rows of `jac` (which has
    /// `cols.len()` columns): a solver's Jacobian can hold further rows below.
    fn jacobian_into(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
        jac: &mut DMatrixViewMut<'_, f64>,
    ) {
        let n = self.len();
        let block = ColumnsOf { cols, scale };
        let mut rows = jac.rows_mut(0, n);
        with_kind!(self, o => {
            let v = self.eval(o, x);
            self.fill(o, &v, 0, &block, &mut residuals[..n], &mut rows)
        })
    }

    /// The residuals at `x` (into `residuals`) and the normal equations of the Jacobian
    /// over `cols` in solver units `scale`, as [`MeasurementModel::jacobian_into`] gives it.
    /// A kind with several rows per point sums them over blocks of points, in parallel
    /// and in a fixed order (so the figures do not depend on the number of threads), and
    /// never holds its Jacobian whole: each block's part stays in the processor's cache.
    fn normal_equations(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
    ) -> Normal {
        let n = self.len();
        let block = ColumnsOf { cols, scale };
        with_kind!(self, o => {
            let v = self.eval(o, x);
            if o.normals_by_blocks() {
                return self.normal_by_blocks(o, &v, 0, &block, &mut residuals[..n]);
            }
            let mut jac = DMatrix::zeros(n, cols.len());
            self.fill(o, &v, 0, &block, &mut residuals[..n], &mut jac.as_view_mut());
            Normal::of(&jac, &residuals[..n])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::params::ModelKind;
    use cablecal_model::kinematics::links_of;
    use cablecal_model::point::Reading;
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};

    fn points() -> Vec<Point> {
        (0..12)
            .map(|i| {
                let t = i as f64;
                Point {
                    q: (0..6).map(|j| (0.3 * t + 0.7 * j as f64).sin()).collect(),
                    reading: Reading::Length(500.0 + t),
                    session: i % 2,
                    xyz: None,
                    group: 0,
                }
            })
            .collect()
    }

    #[test]
    fn position_jacobian_matches_finite_differences() {
        let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        let layout = Layout::new(ModelKind::Dh, &links_of(&robot), 2);
        let mut x = layout.vector_from(&robot, Vector3::new(240.0, -450.0, 20.0), &[3.0, -2.0]);
        for (j, v) in x.iter_mut().enumerate() {
            *v += 1e-3 * ((j as f64) * 1.3).cos();
        }
        let pts = points();
        let m = MeasurementModel::new(&layout, &pts);
        let cols: Vec<usize> = (0..layout.len()).collect();
        let scale = vec![1.0; cols.len()];
        for i in [0, 5] {
            let (p, jac) = m.position_jacobian(&x, i, &cols, &scale);
            for &c in &cols {
                let h = 1e-6;
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[c] += h;
                xm[c] -= h;
                let fd = (m.position_jacobian(&xp, i, &[], &[]).0
                    - m.position_jacobian(&xm, i, &[], &[]).0)
                    / (2.0 * h);
                let err = (fd - jac.column(c)).norm();
                assert!(
                    err < 1e-4 * (1.0 + fd.norm()),
                    "{}: {fd} {}",
                    layout.params()[c].name,
                    jac.column(c)
                );
            }
            // The cable length is the distance of that point from the anchor.
            let r = m.residual_at(&x, i);
            let offset = x[layout.offset_index(pts[i].session)];
            let gain = 1.0 + x[layout.gain_index()];
            let len = gain * (p - layout.anchor(&x)).norm() + offset - pts[i].length().unwrap();
            assert!((r - len).abs() < 1e-9);
        }
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences_for_every_parameter() {
        let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        // Harmonics up to order 3 check the recurrence's columns too.
        for (model, order) in [
            (ModelKind::Dh, 1),
            (ModelKind::Hayati, 1),
            (ModelKind::Dh, 3),
        ] {
            let layout =
                Layout::for_measurement(model, &links_of(&robot), 2, Measurement::Cable, order);
            let mut x = layout.vector_from(&robot, Vector3::new(240.0, -450.0, 20.0), &[3.0, -2.0]);
            // Move away from the symmetric nominal point so no derivative vanishes by accident.
            for (j, v) in x.iter_mut().enumerate() {
                *v += 1e-3 * ((j as f64) * 1.7).sin();
            }
            let x = x;
            let pts = points();
            let m = MeasurementModel::new(&layout, &pts);
            let cols: Vec<usize> = (0..layout.len()).collect();
            let scale = vec![1.0; cols.len()];
            let mut r = vec![0.0; pts.len()];
            let mut jac = DMatrix::zeros(0, 0);
            m.jacobian(&x, &cols, &scale, &mut r, &mut jac);
            for c in cols {
                let h = if layout.params()[c].is_angle {
                    1e-7
                } else {
                    1e-5
                };
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[c] += h;
                xm[c] -= h;
                let rp = m.residual_vec(&xp);
                let rm = m.residual_vec(&xm);
                for i in 0..pts.len() {
                    let fd = (rp[i] - rm[i]) / (2.0 * h);
                    let tol = 1e-5 * (1.0 + fd.abs());
                    assert!(
                        (fd - jac[(i, c)]).abs() < tol,
                        "{model:?} {}: point {i}: fd {fd} analytic {}",
                        layout.params()[c].name,
                        jac[(i, c)]
                    );
                }
            }
        }
    }
}

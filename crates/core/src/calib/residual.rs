//! The measurement models and their analytic Jacobian: the cable length here, the
//! tracker's point and pose in [`tracker`]. Every model is a vector of residual rows,
//! [`Measurement::rows`] per point, in millimetres (or millimetre equivalents): the
//! identification methods see rows and never which measurement made them.
//!
//! For point i in session s: `r_i = (1 + g) |T(q_i + Δq_i) * tool + a_i - P0| + c_s - L_i`,
//! where g is the sensor's gain error (held at zero unless freed), `Δq_i` the joint errors
//! of [`cablecal_model::joint_error`] (zero unless their parameters are freed), and `a_i` is zero
//! except in the xyz-anchored variant, where it is the controller's flange position minus
//! the nominal model's (so the model becomes "controller FK + correction").
//!
//! A joint error enters only through its joint's angle, so its Jacobian column is the θ
//! column of that joint times the error's regressor (lever arm, sin q or cos q).

mod row_model;
mod tracker;

use super::normal::Normal;
use super::params::{Layout, Measurement};
use super::solve::rows::RowModel;
use cablecal_model::joint_error::{for_each_harmonic, gravity_lever, harmonic_error};
use cablecal_model::kinematics::{
    JointTrig, LINK_PARAMS, Link, LinkTrig, MAX_LINKS, flange_pose, flange_pose_trig,
    tool_point_with_derivatives_trig,
};
use cablecal_model::point::Point;
use nalgebra::{DMatrix, DMatrixViewMut, Vector3};

/// Residual rows of a dataset under a parameter layout.
#[derive(Debug, Clone)]
pub struct MeasurementModel<'a> {
    pub layout: &'a Layout,
    pub points: &'a [Point],
    /// Per-point additive position correction (xyz-anchored variant), or empty.
    anchoring: Vec<Vector3<f64>>,
    /// Cosine and sine of every joint angle, `joints` per point.
    trig: Vec<JointTrig>,
    joints: usize,
    /// Gravity lever arm (m) of every compliant joint, `layout.compliance().len()` per point.
    levers: Vec<f64>,
    /// Row weights of every point (position, orientation; tracker measurements only).
    weights: Vec<[f64; 2]>,
}

/// Points above which a tracker's normal equations are summed from two halves: a block of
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

/// Compliance per compliant joint, then per joint the (sine, cosine) amplitudes of each
/// harmonic order.
type JointErrorParams = (Vec<f64>, Vec<Vec<[f64; 2]>>);

/// Link trigonometry, anchor, tool and gain of one parameter vector.
struct Evaluator {
    links: [LinkTrig; MAX_LINKS],
    n_links: usize,
    /// The anchor of every recording.
    anchors: Vec<Vector3<f64>>,
    tool: Vector3<f64>,
    gain: f64,
    /// The joint errors' parameters, when any is non-zero.
    joint_errors: Option<JointErrorParams>,
    /// Every tracker setup's rotation, translation and target turn (empty for a cable).
    setups: Vec<tracker::Frames>,
}

fn joint_trig_of(points: &[Point]) -> (Vec<JointTrig>, usize) {
    let joints = points.first().map_or(0, |p| p.q.len());
    let trig = points
        .iter()
        .flat_map(|p| p.q.iter().map(|v| (v.cos(), v.sin())))
        .collect();
    (trig, joints)
}

fn levers_of(layout: &Layout, points: &[Point]) -> Vec<f64> {
    let nominal = layout.nominal_links();
    points
        .iter()
        .flat_map(|p| {
            layout
                .compliance()
                .iter()
                .map(|&(j, _)| gravity_lever(nominal, &p.q, j))
        })
        .collect()
}

/// The row weights of every point of a tracker measurement (see [`tracker`]).
fn weights_of(layout: &Layout, points: &[Point]) -> Vec<[f64; 2]> {
    if !layout.measurement.is_tracker() {
        return Vec::new();
    }
    let (mm, deg) = (layout.sigma.mm, layout.sigma.deg);
    let floor_mm = weight_floor(points.iter().filter_map(|p| p.target.as_ref()?.sigma_mm));
    let floor_deg = weight_floor(points.iter().filter_map(|p| p.target.as_ref()?.sigma_deg));
    points
        .iter()
        .map(|p| {
            let t = p.target.as_ref();
            // The floor bounds what a row claims of itself, not the default `--sigma`.
            let own_mm = t.and_then(|t| t.sigma_mm).map_or(mm, |s| s.max(floor_mm));
            let own_deg = t
                .and_then(|t| t.sigma_deg)
                .map_or(deg, |s| s.max(floor_deg));
            [mm / own_mm, mm / own_deg.to_radians()]
        })
        .collect()
}

/// How much more than the median row one row may weigh: a row that claims a far smaller
/// deviation than the others (an export glitch, 1e-9 mm) would otherwise decide the fit
/// alone and make the solver crawl.
pub const MAX_WEIGHT_OVER_MEDIAN: f64 = 100.0;

/// The least standard deviation a row is weighed by: the median of the rows' own over
/// [`MAX_WEIGHT_OVER_MEDIAN`] (none when no row has its own).
fn weight_floor(sigmas: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = sigmas.collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2] / MAX_WEIGHT_OVER_MEDIAN
}

impl<'a> MeasurementModel<'a> {
    pub fn new(layout: &'a Layout, points: &'a [Point]) -> Self {
        let (trig, joints) = joint_trig_of(points);
        MeasurementModel {
            layout,
            points,
            anchoring: Vec::new(),
            trig,
            joints,
            levers: levers_of(layout, points),
            weights: weights_of(layout, points),
        }
    }

    /// Residual rows per point.
    pub fn rows(&self) -> usize {
        self.layout.measurement.rows()
    }

    /// The measurement of this model.
    pub fn measurement(&self) -> Measurement {
        self.layout.measurement
    }

    /// The row weights (position, orientation) of point `i` of a tracker measurement: a
    /// row divided by its weight is in mm (position) or radians (orientation).
    pub fn weights(&self, i: usize) -> [f64; 2] {
        self.weights.get(i).copied().unwrap_or([1.0, 1.0])
    }

    /// The xyz-anchored variant: positions are the recorded x, y, z plus the change of the
    /// flange position between the `controller`'s links (which computed x, y, z) and the
    /// current parameters. Points without x, y, z are refused by the caller before this
    /// is built.
    pub fn anchored(layout: &'a Layout, points: &'a [Point], controller: &[Link]) -> Self {
        let anchoring = points
            .iter()
            .map(|p| {
                let xyz = p.xyz.unwrap_or([0.0; 3]);
                Vector3::new(xyz[0], xyz[1], xyz[2]) - flange_pose(controller, &p.q).origin
            })
            .collect();
        let (trig, joints) = joint_trig_of(points);
        MeasurementModel {
            layout,
            points,
            anchoring,
            trig,
            joints,
            levers: levers_of(layout, points),
            weights: weights_of(layout, points),
        }
    }

    /// Divides every tracker row by its weight, so positions are in mm and orientations
    /// in radians (the form [`crate::calib::metrics::Metrics::of_rows`] reads); a cable's
    /// rows are left as they are.
    pub fn unweighted(&self, rows: &mut [f64]) {
        if !self.layout.measurement.is_tracker() {
            return;
        }
        for (i, chunk) in rows.chunks_mut(self.rows()).enumerate() {
            let [wp, wo] = self.weights(i);
            for (k, v) in chunk.iter_mut().enumerate() {
                *v /= if k < 3 { wp } else { wo };
            }
        }
    }

    /// Number of residual rows.
    pub fn len(&self) -> usize {
        self.points.len() * self.rows()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn correction(&self, i: usize) -> Vector3<f64> {
        self.anchoring
            .get(i)
            .copied()
            .unwrap_or_else(Vector3::zeros)
    }

    fn point_trig(&self, i: usize) -> &[JointTrig] {
        &self.trig[i * self.joints..(i + 1) * self.joints]
    }

    fn point_levers(&self, i: usize) -> &[f64] {
        let n = self.layout.compliance().len();
        &self.levers[i * n..(i + 1) * n]
    }

    /// Trigonometry of the link angles of point `i`: the recorded joints plus the joint
    /// errors of `errors`, if any.
    fn link_angle_trig(
        &self,
        errors: &Option<JointErrorParams>,
        i: usize,
    ) -> [JointTrig; MAX_LINKS] {
        let mut out = [(1.0, 0.0); MAX_LINKS];
        let recorded = self.point_trig(i);
        let n = recorded.len().min(MAX_LINKS);
        out[..n].copy_from_slice(&recorded[..n]);
        let Some((compliance, harmonic)) = errors else {
            return out;
        };
        let mut dq = [0.0; MAX_LINKS];
        for ((&(j, _), c), lever) in self
            .layout
            .compliance()
            .iter()
            .zip(compliance)
            .zip(self.point_levers(i))
        {
            dq[j] += c * lever;
        }
        for (k, (h, &(cq, sq))) in harmonic.iter().zip(recorded).enumerate().take(n) {
            dq[k] += harmonic_error(h, (sq, cq));
        }
        for k in 0..n {
            let (s, c) = (self.points[i].q[k] + dq[k]).sin_cos();
            out[k] = (c, s);
        }
        out
    }

    fn link_trig(&self, x: &[f64]) -> ([LinkTrig; MAX_LINKS], usize) {
        let layout = self.layout;
        let n = layout.links.min(MAX_LINKS);
        let mut out = [LinkTrig::default(); MAX_LINKS];
        for (l, t) in out.iter_mut().enumerate().take(n) {
            let v = |k| x[layout.link_param(l, k)];
            *t = LinkTrig::of(&Link {
                alpha: v(0),
                a: v(1),
                d: v(2),
                theta: v(3),
                beta: v(4),
            });
        }
        (out, n)
    }

    /// The per-parameter-vector quantities every residual needs.
    fn evaluator(&self, x: &[f64]) -> Evaluator {
        let (links, n_links) = self.link_trig(x);
        Evaluator {
            links,
            n_links,
            anchors: (0..self.layout.anchors())
                .map(|r| self.layout.anchor_at(x, r))
                .collect(),
            tool: self.layout.tool(x),
            gain: 1.0 + x[self.layout.gain_index()],
            joint_errors: self.joint_error_params(x),
            setups: self.setup_frames(x),
        }
    }

    fn joint_error_params(&self, x: &[f64]) -> Option<JointErrorParams> {
        let layout = self.layout;
        if !layout.has_joint_errors(x) {
            return None;
        }
        let e = layout.joint_errors(x);
        Some((e.compliance.iter().map(|c| c.1).collect(), e.harmonic))
    }

    /// Cable vector (attachment minus anchor) of point `i`, with an extra position offset.
    fn cable(&self, e: &Evaluator, i: usize, extra: Vector3<f64>) -> Vector3<f64> {
        let trig = self.link_angle_trig(&e.joint_errors, i);
        flange_pose_trig(&e.links[..e.n_links], &trig[..e.n_links]).transform(&e.tool)
            + self.correction(i)
            + extra
            - e.anchors[self.layout.anchor_of(self.points[i].session)]
    }

    /// Residual of point `i` given its cable vector.
    fn residual_of_cable(&self, x: &[f64], e: &Evaluator, i: usize, cable: &Vector3<f64>) -> f64 {
        let p = &self.points[i];
        e.gain * cable.norm() + x[self.layout.offset_index(p.session)] - p.length
    }

    /// The residual rows of point `i`.
    fn point_rows(&self, x: &[f64], e: &Evaluator, i: usize) -> tracker::Rows {
        if self.layout.measurement.is_tracker() {
            return self.tracker_rows(e, i);
        }
        let mut out = [0.0; 6];
        out[0] = self.residual_of_cable(x, e, i, &self.cable(e, i, Vector3::zeros()));
        out
    }

    /// Residual rows (model minus measurement, mm) into `out`.
    pub fn residuals(&self, x: &[f64], out: &mut [f64]) {
        let e = self.evaluator(x);
        let m = self.rows();
        for (i, chunk) in out.chunks_mut(m).enumerate().take(self.points.len()) {
            chunk.copy_from_slice(&self.point_rows(x, &e, i)[..m]);
        }
    }

    /// Residual row `i` (mm).
    pub fn residual_at(&self, x: &[f64], i: usize) -> f64 {
        let mut out = [0.0];
        self.residuals_of(x, &[i], &mut out);
        out[0]
    }

    /// Residual rows `idx` (mm) into `out`. A point's rows next to each other in `idx` are
    /// computed together.
    pub fn residuals_of(&self, x: &[f64], idx: &[usize], out: &mut [f64]) {
        let e = self.evaluator(x);
        let m = self.rows();
        let mut last: Option<(usize, tracker::Rows)> = None;
        for (&i, r) in idx.iter().zip(out.iter_mut()) {
            let rows = match last {
                Some((point, rows)) if point == i / m => rows,
                _ => self.point_rows(x, &e, i / m),
            };
            *r = rows[i % m];
            last = Some((i / m, rows));
        }
    }

    /// The residual rows of point `i` (the first [`MeasurementModel::rows`] entries) and
    /// their gradients: `grad[j][r]` is row `r`'s derivative with respect to parameter `j`.
    pub fn point_gradient(&self, x: &[f64], i: usize, grad: &mut [[f64; 6]]) -> [f64; 6] {
        if self.layout.measurement.is_tracker() {
            return self.tracker_gradient(&self.evaluator(x), i, grad);
        }
        let mut row = vec![0.0; self.layout.len()];
        let r = self.gradient(x, i, &mut row);
        for (g, v) in grad.iter_mut().zip(row) {
            *g = [v, 0.0, 0.0, 0.0, 0.0, 0.0];
        }
        [r, 0.0, 0.0, 0.0, 0.0, 0.0]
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

    /// How each residual row changes with a position error of its point (base frame):
    /// for a cable the unit vector from the anchor to the attachment times the gain, for a
    /// tracker the row of the setup rotation (zero for orientation rows); and the rows, at
    /// `x` with `extra`.
    pub fn directions_with(
        &self,
        x: &[f64],
        extra: &dyn Fn(&[f64]) -> Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<f64>) {
        if self.layout.measurement.is_tracker() {
            return self.tracker_directions_with(x, extra);
        }
        let e = self.evaluator(x);
        let mut dirs = Vec::with_capacity(self.len());
        let mut res = Vec::with_capacity(self.len());
        for (i, p) in self.points.iter().enumerate() {
            let cable = self.cable(&e, i, extra(&p.q));
            let dist = cable.norm();
            dirs.push(if dist > 0.0 {
                cable * (e.gain / dist)
            } else {
                Vector3::zeros()
            });
            res.push(self.residual_of_cable(x, &e, i, &cable));
        }
        (dirs, res)
    }

    /// Residual vector as a new allocation.
    pub fn residual_vec(&self, x: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; self.len()];
        self.residuals(x, &mut r);
        r
    }

    /// Mean squared residual row (the paper's objective, equation 5), mm².
    pub fn cost(&self, x: &[f64]) -> f64 {
        if self.points.is_empty() {
            return 0.0;
        }
        let e = self.evaluator(x);
        let m = self.rows();
        let sum: f64 = (0..self.points.len())
            .map(|i| square_sum(&self.point_rows(x, &e, i)[..m]))
            .sum();
        sum / self.len() as f64
    }

    /// [`MeasurementModel::cost`] from the residual rows `r` of [`MeasurementModel::residuals`]
    /// at some point, summed point by point.
    pub fn cost_of(&self, r: &[f64]) -> f64 {
        if self.points.is_empty() {
            return 0.0;
        }
        let sum: f64 = r[..self.len()].chunks(self.rows()).map(square_sum).sum();
        sum / self.len() as f64
    }

    /// As [`MeasurementModel::jacobian_into`], into `jac` resized to N x cols.len().
    pub fn jacobian(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
        jac: &mut DMatrix<f64>,
    ) {
        RowModel::jacobian(self, x, cols, scale, residuals, jac)
    }

    /// The residuals and the Jacobian over the parameters `cols` (full-vector indices),
    /// each column times `scale[k]`, into the first `N` rows of `jac` (which has
    /// `cols.len()` columns): a solver's Jacobian can hold further rows below.
    pub fn jacobian_into(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
        jac: &mut DMatrixViewMut<'_, f64>,
    ) {
        let n = self.len();
        if self.layout.measurement.is_tracker() {
            return self.tracker_jacobian(x, cols, scale, residuals, jac);
        }
        let mut row = vec![0.0; self.layout.len()];
        let (links, n_links) = self.link_trig(x);
        let errors = self.joint_error_params(x);
        for i in 0..n {
            residuals[i] = self.gradient_with(&links[..n_links], &errors, x, i, &mut row);
            for (k, &c) in cols.iter().enumerate() {
                jac[(i, k)] = row[c] * scale[k];
            }
        }
    }

    /// The residuals at `x` (into `residuals`) and the normal equations of the Jacobian
    /// over `cols` in solver units `scale`, as [`MeasurementModel::jacobian_into`] gives it.
    /// A tracker's are summed over blocks of points, in parallel and in a fixed order (so
    /// the figures do not depend on the number of threads), and its Jacobian is never held
    /// whole: each block's part stays in the processor's cache.
    pub fn normal_equations(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
    ) -> Normal {
        let n = self.len();
        if !self.layout.measurement.is_tracker() {
            let mut jac = DMatrix::zeros(n, cols.len());
            self.jacobian_into(x, cols, scale, residuals, &mut jac.as_view_mut());
            return Normal::of(&jac, &residuals[..n]);
        }
        let block = ColumnsOf { cols, scale };
        self.tracker_normal(&self.evaluator(x), 0, &block, &mut residuals[..n])
    }

    /// The normal equations of the tracker rows of the points from `first` on that
    /// `residuals` has room for: halves of more than [`NORMAL_BLOCK_POINTS`] points in
    /// parallel, then their sum.
    fn tracker_normal(
        &self,
        e: &Evaluator,
        first: usize,
        block: &ColumnsOf<'_>,
        residuals: &mut [f64],
    ) -> Normal {
        let m = self.rows();
        let count = residuals.len() / m;
        if count > NORMAL_BLOCK_POINTS {
            let half = count / 2;
            let (r1, r2) = residuals.split_at_mut(half * m);
            let (a, b) = rayon::join(
                || self.tracker_normal(e, first, block, r1),
                || self.tracker_normal(e, first + half, block, r2),
            );
            return a + &b;
        }
        let (rows, k) = (residuals.len(), block.cols.len());
        let mut jac = DMatrix::zeros(rows, k + 1);
        self.tracker_fill(e, first, block, residuals, &mut jac.columns_mut(0, k));
        jac.column_mut(k).copy_from_slice(residuals);
        Normal::of_augmented(&jac)
    }

    fn tracker_jacobian(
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
        self.tracker_fill(
            &self.evaluator(x),
            0,
            &block,
            &mut residuals[..n],
            &mut rows,
        );
    }

    /// The tracker rows of the points from `first` on that `jac` (and `residuals`) has room
    /// for, one after the other.
    fn tracker_fill(
        &self,
        e: &Evaluator,
        first: usize,
        block: &ColumnsOf<'_>,
        residuals: &mut [f64],
        jac: &mut DMatrixViewMut<'_, f64>,
    ) {
        let m = self.rows();
        let mut grad = vec![[0.0; 6]; self.layout.len()];
        for i in 0..residuals.len() / m {
            let rows = self.tracker_gradient(e, first + i, &mut grad);
            residuals[m * i..m * (i + 1)].copy_from_slice(&rows[..m]);
            for (k, (&c, &s)) in block.cols.iter().zip(block.scale).enumerate() {
                for r in 0..m {
                    jac[(m * i + r, k)] = grad[c][r] * s;
                }
            }
        }
    }

    /// Residual row `i` and its gradient with respect to every parameter.
    pub fn gradient(&self, x: &[f64], i: usize, grad: &mut [f64]) -> f64 {
        if self.layout.measurement.is_tracker() {
            let m = self.rows();
            let mut all = vec![[0.0; 6]; self.layout.len()];
            let rows = self.point_gradient(x, i / m, &mut all);
            for (g, a) in grad.iter_mut().zip(&all) {
                *g = a[i % m];
            }
            return rows[i % m];
        }
        let (links, n_links) = self.link_trig(x);
        self.gradient_with(&links[..n_links], &self.joint_error_params(x), x, i, grad)
    }

    fn gradient_with(
        &self,
        links: &[LinkTrig],
        errors: &Option<JointErrorParams>,
        x: &[f64],
        i: usize,
        grad: &mut [f64],
    ) -> f64 {
        let layout = self.layout;
        let n_links = links.len();
        let p = &self.points[i];
        let tool = layout.tool(x);
        let mut d_point = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
        let trig = self.link_angle_trig(errors, i);
        let (pos, pose) =
            tool_point_with_derivatives_trig(links, &trig[..n_links], &tool, &mut d_point);
        let a0 = layout.session_anchor_index(p.session);
        let diff = pos + self.correction(i) - Vector3::new(x[a0], x[a0 + 1], x[a0 + 2]);
        let dist = diff.norm();
        let gain = 1.0 + x[layout.gain_index()];
        let u = if dist > 0.0 {
            diff * (gain / dist)
        } else {
            Vector3::zeros()
        };
        grad.iter_mut().for_each(|g| *g = 0.0);
        for l in 0..n_links {
            for k in 0..LINK_PARAMS {
                grad[layout.link_param(l, k)] = u.dot(&d_point[LINK_PARAMS * l + k]);
            }
        }
        let t0 = layout.tool_index();
        let ut = pose.rotation.transpose() * u;
        for k in 0..3 {
            grad[a0 + k] = -u[k];
            grad[t0 + k] = ut[k];
        }
        let oi = layout.offset_index(p.session);
        grad[oi] = 1.0;
        grad[layout.gain_index()] = dist;
        self.joint_error_gradient(i, grad);
        gain * dist + x[oi] - p.length
    }

    /// The cable attachment point of point `i` (base frame, mm) and its derivative with
    /// respect to the parameters `cols`, each column times `scale[k]` (3 x cols.len()).
    /// The anchor, the offsets and the gain do not move the point: their columns are zero.
    pub fn position_jacobian(
        &self,
        x: &[f64],
        i: usize,
        cols: &[usize],
        scale: &[f64],
    ) -> (Vector3<f64>, DMatrix<f64>) {
        let layout = self.layout;
        let (links, n_links) = self.link_trig(x);
        let trig = self.link_angle_trig(&self.joint_error_params(x), i);
        let mut d_point = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
        let (pos, pose) = tool_point_with_derivatives_trig(
            &links[..n_links],
            &trig[..n_links],
            &layout.tool(x),
            &mut d_point,
        );
        let mut out = DMatrix::zeros(3, cols.len());
        for axis in 0..3 {
            let mut grad = vec![0.0; layout.len()];
            for l in 0..n_links {
                for k in 0..LINK_PARAMS {
                    grad[layout.link_param(l, k)] = d_point[LINK_PARAMS * l + k][axis];
                }
            }
            for k in 0..3 {
                grad[layout.tool_index() + k] = pose.rotation[(axis, k)];
            }
            self.joint_error_gradient(i, &mut grad);
            for (c, (&j, &s)) in cols.iter().zip(scale).enumerate() {
                out[(axis, c)] = grad[j] * s;
            }
        }
        (pos + self.correction(i), out)
    }

    /// The joint-error columns from the θ columns already in `grad` (one entry, or one
    /// array of rows, per parameter).
    fn joint_error_gradient<T: Scaled>(&self, i: usize, grad: &mut [T]) {
        let layout = self.layout;
        for (&(j, c), lever) in layout.compliance().iter().zip(self.point_levers(i)) {
            grad[c] = grad[layout.link_param(j, 3)].times(*lever);
        }
        for (k, &(cq, sq)) in self.point_trig(i).iter().enumerate().take(layout.links) {
            let d_theta = grad[layout.link_param(k, 3)];
            for_each_harmonic(layout.harmonic_order(), (sq, cq), |h, s, c| {
                grad[layout.harmonic_index(k, 2 * h)] = d_theta.times(s);
                grad[layout.harmonic_index(k, 2 * h + 1)] = d_theta.times(c);
            });
        }
    }
}

/// A gradient entry that can be scaled: one row's value, or the rows of a point.
trait Scaled: Copy {
    fn times(self, k: f64) -> Self;
}

impl Scaled for f64 {
    fn times(self, k: f64) -> Self {
        self * k
    }
}

impl Scaled for tracker::Rows {
    fn times(self, k: f64) -> Self {
        self.map(|v| v * k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::params::ModelKind;
    use cablecal_model::kinematics::links_of;
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};

    #[test]
    fn no_row_weighs_more_than_a_hundred_median_rows() {
        assert_eq!(weight_floor([0.05, 0.05, 1e-9, 0.04].into_iter()), 0.0005);
        assert_eq!(weight_floor(std::iter::empty()), 0.0);
    }

    fn points() -> Vec<Point> {
        (0..12)
            .map(|i| {
                let t = i as f64;
                Point {
                    q: (0..6).map(|j| (0.3 * t + 0.7 * j as f64).sin()).collect(),
                    length: 500.0 + t,
                    session: i % 2,
                    xyz: None,
                    group: 0,
                    target: None,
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
                    layout.params[c].name,
                    jac.column(c)
                );
            }
            // The cable length is the distance of that point from the anchor.
            let r = m.residual_at(&x, i);
            let offset = x[layout.offset_index(pts[i].session)];
            let gain = 1.0 + x[layout.gain_index()];
            let len = gain * (p - layout.anchor(&x)).norm() + offset - pts[i].length;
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
                let h = if layout.params[c].is_angle {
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
                        layout.params[c].name,
                        jac[(i, c)]
                    );
                }
            }
        }
    }
}

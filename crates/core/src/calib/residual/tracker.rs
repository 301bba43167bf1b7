//! The tracker measurement models, `point` and `pose`, and their analytic Jacobian.
//!
//! For point i in session (tracker setup) s, with flange pose `(R_f, o_f)` at the joint
//! angles plus their errors, target point `t` and target turn `R_t = T0 E(τ)` in the
//! flange, and setup transform `M_s = S0_s E(σ_s)`, `u_s`:
//! - position rows (mm): `w_p (M_s (R_f t + o_f) + u_s - y_i)`;
//! - orientation rows (pose only): `w_o vee(skew(Y_i^T M_s R_f R_t))`, the sine of the
//!   angle between measured and modelled orientation times its axis (radians, exact to
//!   second order and smooth, so its derivative is exact), in the measured target's frame.
//!
//! `E(a, b, c) = Rz(c) Ry(b) Rx(a)` turns by small angles from a fixed rotation (`S0`, `T0`:
//! the layout's frames from the first guess). The weights make every row a millimetre
//! equivalent: `w_p = σ_p / σ_i` and `w_o = σ_p / σ_o,i` (σ_p, σ_o: the configured
//! position and orientation deviations; σ_i: a row's own, when the file gives one).
//! A point without a measured target (a pose drawn for the identifiability analysis) is
//! taken as measured exactly where the model puts it: its residuals are zero and its
//! Jacobian is the model's.

use super::{Evaluator, MeasurementModel};
use crate::calib::rotation::small_turn;
use cablecal_model::kinematics::{LINK_PARAMS, MAX_LINKS, tool_pose_with_derivatives_trig};
use nalgebra::{Matrix3, Vector3};

/// Rows of one tracker point: residuals and, when asked, each parameter's column.
pub(super) type Rows = [f64; 6];

/// `vee((A - A^T) / 2)`.
fn vee_skew(a: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        a[(2, 1)] - a[(1, 2)],
        a[(0, 2)] - a[(2, 0)],
        a[(1, 0)] - a[(0, 1)],
    )
}

/// What a tracker row needs of one setup at one parameter vector.
pub(super) struct Frames {
    /// Setup rotation, its three angle derivatives and translation.
    m: Matrix3<f64>,
    dm: [Matrix3<f64>; 3],
    u: Vector3<f64>,
    /// Target turn in the flange and its angle derivatives (pose).
    rt: Matrix3<f64>,
    drt: [Matrix3<f64>; 3],
}

impl MeasurementModel<'_> {
    /// The frames of every session (none for a cable), once per parameter vector.
    pub(super) fn setup_frames(&self, x: &[f64]) -> Vec<Frames> {
        if !self.layout.measurement.is_tracker() {
            return Vec::new();
        }
        (0..self.layout.sessions)
            .map(|s| self.frames(x, s))
            .collect()
    }

    fn frames(&self, x: &[f64], session: usize) -> Frames {
        let l = self.layout;
        let v = |k| x[l.setup_index(session, k)];
        let (e, de) = small_turn(v(3), v(4), v(5));
        let s0 = l.setup_frame(session);
        let t = |k| x[l.turn_index(k)];
        let (et, det) = small_turn(t(0), t(1), t(2));
        let t0 = l.target_frame();
        Frames {
            m: s0 * e,
            dm: de.map(|d| s0 * d),
            u: Vector3::new(v(0), v(1), v(2)),
            rt: t0 * et,
            drt: det.map(|d| t0 * d),
        }
    }

    /// Residual rows of tracker point `i` (as many as the measurement has).
    pub(super) fn tracker_rows(&self, e: &Evaluator, i: usize) -> Rows {
        let (pos, rot) = self.tracker_prediction_with(e, i);
        self.rows_of(i, &pos, &rot)
    }

    /// The modelled target position and orientation of point `i` in its tracker's frame.
    fn tracker_prediction_with(&self, e: &Evaluator, i: usize) -> (Vector3<f64>, Matrix3<f64>) {
        let trig = self.link_angle_trig(&e.joint_errors, i);
        let pose =
            cablecal_model::kinematics::flange_pose_trig(&e.links[..e.n_links], &trig[..e.n_links]);
        let f = &e.setups[self.points[i].session];
        (
            f.m * pose.transform(&e.tool) + f.u,
            f.m * pose.rotation * f.rt,
        )
    }

    /// The measured target of point `i`, or the model's own prediction when there is none.
    fn measured(
        &self,
        i: usize,
        pos: &Vector3<f64>,
        rot: &Matrix3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        match &self.points[i].target {
            Some(t) => (
                Vector3::from(t.position),
                t.rotation
                    .map_or(*rot, |r| Matrix3::from_fn(|a, b| r[a][b])),
            ),
            None => (*pos, *rot),
        }
    }

    fn rows_of(&self, i: usize, pos: &Vector3<f64>, rot: &Matrix3<f64>) -> Rows {
        let (y, yr) = self.measured(i, pos, rot);
        let [wp, wo] = self.weights[i];
        let dp = (pos - y) * wp;
        let mut out = [0.0; 6];
        out[..3].copy_from_slice(dp.as_slice());
        if self.rows() == 6 {
            let o = vee_skew(&(yr.transpose() * rot)) * wo;
            out[3..].copy_from_slice(o.as_slice());
        }
        out
    }

    /// As [`MeasurementModel::directions_with`] for a tracker: `extra(q)` moves the target
    /// in the base frame.
    pub(super) fn tracker_directions_with(
        &self,
        x: &[f64],
        extra: &dyn Fn(&[f64]) -> Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<f64>) {
        let e = self.evaluator(x);
        let m = self.rows();
        let mut dirs = Vec::with_capacity(self.len());
        let mut res = Vec::with_capacity(self.len());
        for (i, p) in self.points.iter().enumerate() {
            let (pos, rot) = self.tracker_prediction_with(&e, i);
            let f = &e.setups[p.session];
            let rows = self.rows_of(i, &(pos + f.m * extra(&p.q)), &rot);
            let wp = self.weights[i][0];
            for (r, &v) in rows.iter().enumerate().take(m) {
                dirs.push(if r < 3 {
                    f.m.row(r).transpose() * wp
                } else {
                    Vector3::zeros()
                });
                res.push(v);
            }
        }
        (dirs, res)
    }

    /// The linear map from a turn `w` (base frame, radians) of the modelled orientation
    /// `rot`, which moves it by `[w]× rot`, to the orientation rows measured against `yr`
    /// with weight `wo`: its columns are the rows of the unit turns about the three axes.
    fn turn_rows(&self, yr: &Matrix3<f64>, rot: &Matrix3<f64>, wo: f64) -> Matrix3<f64> {
        let yr_t = yr.transpose();
        let mut map = Matrix3::zeros();
        for k in 0..3 {
            let turned = Vector3::ith(k, 1.0).cross_matrix() * rot;
            map.set_column(k, &(vee_skew(&(yr_t * turned)) * wo));
        }
        map
    }

    /// Residual rows of tracker point `i` and the column of every parameter in `grad`
    /// (one `Rows` per parameter of the layout).
    pub(super) fn tracker_gradient(&self, e: &Evaluator, i: usize, grad: &mut [Rows]) -> Rows {
        let layout = self.layout;
        let n_links = e.n_links;
        let trig = self.link_angle_trig(&e.joint_errors, i);
        let mut d_point = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
        let mut d_axis = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
        let (p, pose) = tool_pose_with_derivatives_trig(
            &e.links[..n_links],
            &trig[..n_links],
            &e.tool,
            &mut d_point,
            &mut d_axis,
        );
        let session = self.points[i].session;
        let f = &e.setups[session];
        let (pos, rot) = (f.m * p + f.u, f.m * pose.rotation * f.rt);
        let rows = self.rows_of(i, &pos, &rot);
        let (_, yr) = self.measured(i, &pos, &rot);
        let [wp, wo] = self.weights[i];
        let column = |dy: Vector3<f64>, d_rot: Option<Matrix3<f64>>| {
            let mut c = [0.0; 6];
            c[..3].copy_from_slice((dy * wp).as_slice());
            if let Some(dr) = d_rot {
                c[3..].copy_from_slice((vee_skew(&(yr.transpose() * dr)) * wo).as_slice());
            }
            c
        };
        let pose_rows = self.rows() == 6;
        grad.iter_mut().for_each(|g| *g = [0.0; 6]);
        // A link parameter turns the flange about `w = M d_axis`, which turns the modelled
        // orientation by `[w]× rot`: its orientation rows are linear in `d_axis`, through
        // `turn_rows` (and its position rows through `M wp`).
        let (move_rows, turn_rows) = (f.m * wp, self.turn_rows(&yr, &rot, wo) * f.m);
        for l in 0..n_links {
            for k in 0..LINK_PARAMS {
                let j = LINK_PARAMS * l + k;
                let mut c = [0.0; 6];
                c[..3].copy_from_slice((move_rows * d_point[j]).as_slice());
                if pose_rows {
                    c[3..].copy_from_slice((turn_rows * d_axis[j]).as_slice());
                }
                grad[layout.link_param(l, k)] = c;
            }
        }
        let mr = f.m * pose.rotation;
        for k in 0..3 {
            grad[layout.tool_index() + k] = column(mr.column(k).into_owned(), None);
            let turn = pose_rows.then(|| mr * f.drt[k]);
            grad[layout.turn_index(k)] = column(Vector3::zeros(), turn);
            grad[layout.setup_index(session, k)] = column(Vector3::ith(k, 1.0), None);
            let dr = pose_rows.then(|| f.dm[k] * pose.rotation * f.rt);
            grad[layout.setup_index(session, 3 + k)] = column(f.dm[k] * p, dr);
        }
        self.joint_error_gradient(i, grad);
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::params::{Layout, Measurement, ModelKind};
    use cablecal_model::kinematics::links_of;
    use cablecal_model::point::{Point, Target};
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};
    use nalgebra::DMatrix;

    fn tracked_points() -> Vec<Point> {
        tracked(10)
    }

    fn tracked(n: usize) -> Vec<Point> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                let turn = small_turn(0.1 * t, -0.2, 0.05 * t).0;
                Point {
                    q: (0..6).map(|j| (0.3 * t + 0.7 * j as f64).sin()).collect(),
                    length: 0.0,
                    session: i % 2,
                    xyz: None,
                    group: 0,
                    target: Some(Target {
                        position: [100.0 + t, -2000.0, 30.0 * t],
                        rotation: Some(std::array::from_fn(|a| {
                            std::array::from_fn(|b| turn[(a, b)])
                        })),
                        sigma_mm: (i % 3 == 0).then_some(0.05),
                        sigma_deg: (i % 4 == 0).then_some(0.02),
                    }),
                }
            })
            .collect()
    }

    #[test]
    fn point_and_pose_jacobians_match_finite_differences() {
        let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        for measurement in [Measurement::Point, Measurement::Pose] {
            let mut layout =
                Layout::for_measurement(ModelKind::Dh, &links_of(&robot), 2, measurement, 2);
            let frames = vec![small_turn(0.4, 1.2, -2.0).0, small_turn(-0.3, 0.2, 2.5).0];
            layout.set_frames(frames, small_turn(1.0, -0.5, 0.3).0);
            let mut x = layout.vector_from(&robot, nalgebra::Vector3::zeros(), &[]);
            for (j, v) in x.iter_mut().enumerate() {
                *v += 1e-2 * ((j as f64) * 1.3).cos();
            }
            let pts = tracked_points();
            let m = MeasurementModel::new(&layout, &pts);
            let cols: Vec<usize> = (0..layout.len()).collect();
            let mut r = vec![0.0; m.len()];
            let mut jac = DMatrix::zeros(0, 0);
            m.jacobian(&x, &cols, &vec![1.0; cols.len()], &mut r, &mut jac);
            assert_eq!(r, m.residual_vec(&x));
            for c in cols {
                let h = 1e-6;
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[c] += h;
                xm[c] -= h;
                let (rp, rm) = (m.residual_vec(&xp), m.residual_vec(&xm));
                for row in 0..m.len() {
                    let fd = (rp[row] - rm[row]) / (2.0 * h);
                    let tol = 1e-5 * (1.0 + fd.abs());
                    let name = &layout.params[c].name;
                    assert!(
                        (fd - jac[(row, c)]).abs() < tol,
                        "{measurement:?} {name} row {row}: {fd} {}",
                        jac[(row, c)]
                    );
                }
                let mut grad = vec![0.0; layout.len()];
                let r7 = m.gradient(&x, 7, &mut grad);
                assert_eq!((r7, grad[c]), (r[7], jac[(7, c)]));
            }
        }
    }

    #[test]
    fn normal_equations_summed_by_blocks_are_those_of_the_whole_jacobian() {
        let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        let layout =
            Layout::for_measurement(ModelKind::Dh, &links_of(&robot), 2, Measurement::Pose, 2);
        let x = layout.vector_from(&robot, nalgebra::Vector3::zeros(), &[]);
        // More points than one block, so that the sum runs over several.
        let pts = tracked(150);
        let m = MeasurementModel::new(&layout, &pts);
        let cols: Vec<usize> = (0..layout.len()).step_by(2).collect();
        let scale: Vec<f64> = (0..cols.len()).map(|k| 1.0 + 0.1 * k as f64).collect();
        let (mut r, mut r2) = (vec![0.0; m.len()], vec![0.0; m.len()]);
        let mut jac = DMatrix::zeros(0, 0);
        m.jacobian(&x, &cols, &scale, &mut r, &mut jac);
        let whole = crate::calib::normal::Normal::of(&jac, &r);
        let blocks = m.normal_equations(&x, &cols, &scale, &mut r2);
        assert_eq!(r, r2);
        assert!((&blocks.gram - &whole.gram).norm() <= 1e-12 * whole.gram.norm());
        assert!((&blocks.a_t_r - &whole.a_t_r).norm() <= 1e-12 * whole.a_t_r.norm());
    }

    #[test]
    fn vee_skew_of_a_small_rotation_is_its_angle_times_its_axis() {
        let axis = Vector3::new(1.0, -2.0, 0.5).normalize();
        let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 0.3);
        let v = vee_skew(r.matrix());
        assert!((v - axis * 0.3f64.sin()).norm() < 1e-15);
    }
}

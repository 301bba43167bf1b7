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

use super::arm::Arm;
use super::observation::{Dirs, Observation, PointAt, Rows};
use crate::calib::params::Layout;
use crate::calib::rotation::small_turn;
use cablecal_model::kinematics::{LINK_PARAMS, MAX_LINKS, tool_pose_with_derivatives_trig};
use cablecal_model::point::Point;
use nalgebra::{Matrix3, Vector3};

/// `vee((A - A^T) / 2)`.
fn vee_skew(a: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        a[(2, 1)] - a[(1, 2)],
        a[(0, 2)] - a[(2, 0)],
        a[(1, 0)] - a[(0, 1)],
    )
}

/// A tracker's point (3 rows) or pose (6 rows) measurement, with every point's row weights.
#[derive(Debug, Clone)]
pub(super) struct Tracker {
    rows: usize,
    /// Row weights of every point (position, orientation).
    weights: Vec<[f64; 2]>,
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

/// The row weights of every point.
fn weights_of(layout: &Layout, points: &[Point]) -> Vec<[f64; 2]> {
    let (mm, deg) = (layout.sigma().mm, layout.sigma().deg);
    let floor_mm = weight_floor(points.iter().filter_map(|p| p.target()?.sigma_mm));
    let floor_deg = weight_floor(points.iter().filter_map(|p| p.target()?.sigma_deg));
    points
        .iter()
        .map(|p| {
            let t = p.target();
            // The floor bounds what a row claims of itself, not the default `--sigma`.
            let own_mm = t.and_then(|t| t.sigma_mm).map_or(mm, |s| s.max(floor_mm));
            let own_deg = t
                .and_then(|t| t.sigma_deg)
                .map_or(deg, |s| s.max(floor_deg));
            [mm / own_mm, mm / own_deg.to_radians()]
        })
        .collect()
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

type At<'m, 'a> = PointAt<'m, 'a, Vec<Frames>>;

fn frames(l: &Layout, x: &[f64], session: usize) -> Frames {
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

impl Tracker {
    /// The tracker measurement of `layout` (3 or 6 rows) over `points`.
    pub(super) fn new(layout: &Layout, points: &[Point], rows: usize) -> Self {
        Tracker {
            rows,
            weights: weights_of(layout, points),
        }
    }

    /// The modelled target position and orientation of the point in its tracker's frame.
    fn prediction(&self, p: &At<'_, '_>) -> (Vector3<f64>, Matrix3<f64>) {
        let pose = p.arm.flange(p.e, p.i);
        let f = &p.at[p.arm.points[p.i].session];
        (
            f.m * pose.transform(&p.e.tool) + f.u,
            f.m * pose.rotation * f.rt,
        )
    }

    /// The measured target of point `i`, or the model's own prediction when there is none.
    fn measured(
        arm: &Arm<'_>,
        i: usize,
        pos: &Vector3<f64>,
        rot: &Matrix3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        match arm.points[i].target() {
            Some(t) => (
                Vector3::from(t.position),
                t.rotation
                    .map_or(*rot, |r| Matrix3::from_fn(|a, b| r[a][b])),
            ),
            None => (*pos, *rot),
        }
    }

    fn rows_of(&self, arm: &Arm<'_>, i: usize, pos: &Vector3<f64>, rot: &Matrix3<f64>) -> Rows {
        let (y, yr) = Self::measured(arm, i, pos, rot);
        let [wp, wo] = self.weights[i];
        let dp = (pos - y) * wp;
        let mut out = [0.0; 6];
        out[..3].copy_from_slice(dp.as_slice());
        if self.rows == 6 {
            let o = vee_skew(&(yr.transpose() * rot)) * wo;
            out[3..].copy_from_slice(o.as_slice());
        }
        out
    }

    /// The linear map from a turn `w` (base frame, radians) of the modelled orientation
    /// `rot`, which moves it by `[w]× rot`, to the orientation rows measured against `yr`
    /// with weight `wo`: its columns are the rows of the unit turns about the three axes.
    fn turn_rows(yr: &Matrix3<f64>, rot: &Matrix3<f64>, wo: f64) -> Matrix3<f64> {
        let yr_t = yr.transpose();
        let mut map = Matrix3::zeros();
        for k in 0..3 {
            let turned = Vector3::ith(k, 1.0).cross_matrix() * rot;
            map.set_column(k, &(vee_skew(&(yr_t * turned)) * wo));
        }
        map
    }
}

impl Observation for Tracker {
    type At = Vec<Frames>;

    fn rows(&self) -> usize {
        self.rows
    }

    /// The frames of every session, once per parameter vector.
    fn at(&self, arm: &Arm<'_>, x: &[f64]) -> Vec<Frames> {
        (0..arm.layout.sessions())
            .map(|s| frames(arm.layout, x, s))
            .collect()
    }

    fn point_rows(&self, p: &At<'_, '_>) -> Rows {
        let (pos, rot) = self.prediction(p);
        self.rows_of(p.arm, p.i, &pos, &rot)
    }

    /// `extra` moves the target in the base frame: a position row changes along its row of
    /// the setup rotation, an orientation row not at all.
    fn point_directions(&self, p: &At<'_, '_>, extra: Vector3<f64>) -> (Rows, Dirs) {
        let (pos, rot) = self.prediction(p);
        let f = &p.at[p.arm.points[p.i].session];
        let rows = self.rows_of(p.arm, p.i, &(pos + f.m * extra), &rot);
        let wp = self.weights[p.i][0];
        let mut dirs = [Vector3::zeros(); 6];
        for (r, d) in dirs.iter_mut().enumerate().take(3) {
            *d = f.m.row(r).transpose() * wp;
        }
        (rows, dirs)
    }

    fn unweight(&self, i: usize, rows: &mut [f64]) {
        let [wp, wo] = self.weights[i];
        for (k, v) in rows.iter_mut().enumerate() {
            *v /= if k < 3 { wp } else { wo };
        }
    }

    fn normals_by_blocks(&self) -> bool {
        true
    }

    fn point_gradient(&self, p: &At<'_, '_>, grad: &mut [Rows]) -> Rows {
        let (arm, i) = (p.arm, p.i);
        let layout = arm.layout;
        let n_links = p.e.n_links;
        let trig = arm.link_angle_trig(p.e, i);
        let mut d_point = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
        let mut d_axis = [Vector3::zeros(); LINK_PARAMS * MAX_LINKS];
        let (pt, pose) = tool_pose_with_derivatives_trig(
            p.e.links(),
            &trig[..n_links],
            &p.e.tool,
            &mut d_point,
            &mut d_axis,
        );
        let session = arm.points[i].session;
        let f = &p.at[session];
        let (pos, rot) = (f.m * pt + f.u, f.m * pose.rotation * f.rt);
        let rows = self.rows_of(arm, i, &pos, &rot);
        let (_, yr) = Self::measured(arm, i, &pos, &rot);
        let [wp, wo] = self.weights[i];
        let column = |dy: Vector3<f64>, d_rot: Option<Matrix3<f64>>| {
            let mut c = [0.0; 6];
            c[..3].copy_from_slice((dy * wp).as_slice());
            if let Some(dr) = d_rot {
                c[3..].copy_from_slice((vee_skew(&(yr.transpose() * dr)) * wo).as_slice());
            }
            c
        };
        let pose_rows = self.rows == 6;
        grad.iter_mut().for_each(|g| *g = [0.0; 6]);
        // A link parameter turns the flange about `w = M d_axis`, which turns the modelled
        // orientation by `[w]× rot`: its orientation rows are linear in `d_axis`, through
        // `turn_rows` (and its position rows through `M wp`).
        let (move_rows, turn_rows) = (f.m * wp, Self::turn_rows(&yr, &rot, wo) * f.m);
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
            grad[layout.setup_index(session, 3 + k)] = column(f.dm[k] * pt, dr);
        }
        arm.joint_error_gradient(i, grad);
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::params::{Layout, Measurement, ModelKind};
    use crate::calib::residual::MeasurementModel;
    use crate::calib::solve::rows::RowModel;
    use cablecal_model::kinematics::links_of;
    use cablecal_model::point::{Point, Reading, Target};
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
                    session: i % 2,
                    xyz: None,
                    group: 0,
                    reading: Reading::Target(Target {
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
            let frames = vec![small_turn(0.4, 1.2, -2.0).0, small_turn(-0.3, 0.2, 2.5).0];
            let layout =
                Layout::for_measurement(ModelKind::Dh, &links_of(&robot), 2, measurement, 2)
                    .with_frames(frames, small_turn(1.0, -0.5, 0.3).0);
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
                    let name = &layout.params()[c].name;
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
    fn no_row_weighs_more_than_a_hundred_median_rows() {
        assert_eq!(weight_floor([0.05, 0.05, 1e-9, 0.04].into_iter()), 0.0005);
        assert_eq!(weight_floor(std::iter::empty()), 0.0);
    }

    #[test]
    fn vee_skew_of_a_small_rotation_is_its_angle_times_its_axis() {
        let axis = Vector3::new(1.0, -2.0, 0.5).normalize();
        let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 0.3);
        let v = vee_skew(r.matrix());
        assert!((v - axis * 0.3f64.sin()).norm() < 1e-15);
    }
}

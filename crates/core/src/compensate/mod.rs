//! Compensation: corrected joint targets that make the calibrated robot go where the
//! nominal model (the controller's) says the original targets go.
//!
//! For a target `q0`, the controller believes the tool point is at `p = FK_nom(q0) t` (`t`
//! in the nominal flange; the calibrated model has its own `t'` for the same point) with
//! the flange orientation `R = R_nom(q0)`; the real (calibrated) robot puts it elsewhere.
//! [`Compensator::compensate`] finds the `q*` closest to `q0` with `FK_cal(q*) t' = p`, by
//! Levenberg–Marquardt on the geometric Jacobian of the calibrated arm, minimising
//! `|p − FK_cal(q) t'|² + w²|rot(R R_cal(q)ᵀ)|² + μ²|q − q0|²`. With `w = 0` (the default
//! for a cable calibration) the orientation is left free and the smallest joint change that
//! puts the point in place wins; with `w > 0` the orientation is matched too, as far as
//! the arm allows (six joints match a whole pose away from singularities). The calibrated
//! model's joint errors (gravity compliance, harmonics) are part of its kinematics here.
//!
//! What a cable calibration cannot see stays as nominal: a cable measures distances from
//! one anchor to one point on the flange, so the arm's rotation about the base axis (joint
//! 1's zero) and its height along it are absorbed by the anchor; and the flange orientation
//! of the calibrated model is inferred from its DH values, never measured, which is why
//! matching it is not the default.

pub mod document;
pub mod targets;

use cablecal_model::joint_error::JointErrors;
use cablecal_model::kinematics::{Link, Pose, flange_pose, joint_frames, links_of};
use cablecal_model::robot::RobotFile;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Millimetres of position error that weigh as much as one radian of orientation error
/// when the orientation is kept (10 mm: 1 mrad counts as 0.01 mm): position first.
pub const ORIENTATION_WEIGHT_MM: f64 = 10.0;
/// Iterations at most.
const MAX_ITERATIONS: usize = 200;
/// The iteration stops when the joint step is below this, rad.
const STEP_TOLERANCE: f64 = 1e-12;
/// Millimetres of error that weigh as much as one radian of joint change away from the
/// original target: next to nothing, except at a singular pose (the wrist stretched out),
/// where it keeps the arm from spinning two joints against each other for a hair of
/// orientation.
pub const JOINT_CHANGE_WEIGHT_MM: f64 = 1e-3;

/// The two models and the tool point a compensation works with.
#[derive(Debug, Clone)]
pub struct Compensator {
    pub nominal: Vec<Link>,
    pub calibrated: Vec<Link>,
    /// Joint errors of the calibrated robot (their lever arms from `nominal`).
    pub errors: JointErrors,
    /// The tool point in the calibrated robot's flange frame, mm (the cable point as the
    /// calibration identified it: a tool offset along the last axis may live in its d6).
    pub tool: Vector3<f64>,
    /// The same physical point in the nominal flange frame, mm: where the program means it.
    pub nominal_tool: Vector3<f64>,
    /// Joint limits, rad.
    pub limits: Vec<(f64, f64)>,
    /// Weight of the orientation error, mm per rad: 0 leaves it free (see the module doc).
    pub orientation_weight_mm: f64,
}

/// One compensated target.
#[derive(Debug, Clone, PartialEq)]
pub struct Compensated {
    /// Corrected joints, rad.
    pub q: Vec<f64>,
    /// `q − original`, rad.
    pub dq: Vec<f64>,
    /// How far the calibrated robot would miss the intended point at the original joints,
    /// mm: the correction the new joints make.
    pub correction_mm: f64,
    /// How far it misses at the corrected joints, mm (0 unless unreachable).
    pub residual_mm: f64,
    /// Angle between the flange orientation of the calibrated robot at the corrected joints
    /// and the nominal one at the original target, degrees (what the correction leaves or
    /// changes of the orientation).
    pub orientation_residual_deg: f64,
    /// Joints (0-based) the corrected target puts outside their limits.
    pub outside_limits: Vec<usize>,
    /// Whether the iteration settled (the residuals say how well the target is met).
    pub converged: bool,
}

/// The rotation vector of `r` (axis times angle), rad, from its quaternion: robust for a
/// product of rotations that rounding has left a hair off orthonormal, where the trace
/// formula's arccosine is not.
fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(
        &nalgebra::Rotation3::from_matrix_unchecked(*r),
    );
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    v * (2.0 * s.atan2(w) / s)
}

impl Compensator {
    /// The compensator of a calibrated robot file against the nominal one: each file's own
    /// tool point (`[cable] tool_mm`), the joint limits of the calibrated file, its joint
    /// errors (lever arms from the nominal geometry, as the calibration models them); the
    /// orientation is matched with `orientation_weight_mm` (0: left free).
    pub fn of_robots(
        nominal: &RobotFile,
        calibrated: &RobotFile,
        orientation_weight_mm: f64,
    ) -> Compensator {
        Compensator {
            nominal: links_of(nominal),
            calibrated: links_of(calibrated),
            errors: JointErrors::of_robot(calibrated),
            tool: Vector3::from(calibrated.cable.tool_mm),
            nominal_tool: Vector3::from(nominal.cable.tool_mm),
            limits: calibrated
                .joints
                .iter()
                .map(|j| (j.min_deg.to_radians(), j.max_deg.to_radians()))
                .collect(),
            orientation_weight_mm,
        }
    }

    /// The compensator of a calibration as a user runs it: `point` (default: the
    /// calibrated file's own cable point, the one point a cable calibration measured) is
    /// the point the targets mean, in the flange coordinates of both files, so that both
    /// sides denote the same physical point. (A nominal table without a cable point of its
    /// own, such as the controller's, would otherwise mean the flange while the calibrated
    /// side meant the cable point: the two differ by the whole tool offset.)
    pub fn of_calibration(
        nominal: &RobotFile,
        calibrated: &RobotFile,
        point: Option<[f64; 3]>,
        orientation_weight_mm: f64,
    ) -> Compensator {
        let point = Vector3::from(point.unwrap_or(calibrated.cable.tool_mm));
        Compensator {
            tool: point,
            nominal_tool: point,
            ..Compensator::of_robots(nominal, calibrated, orientation_weight_mm)
        }
    }

    /// Pose of the calibrated robot at commanded joints `q`, with its joint errors.
    fn calibrated_pose(&self, q: &[f64]) -> (Pose, Vec<f64>) {
        let moved = self.errors.apply(&self.nominal, q);
        (flange_pose(&self.calibrated, &moved), moved)
    }

    /// Position and weighted orientation error of the calibrated robot at `q` against
    /// the target pose, and its geometric Jacobian (6 × joints).
    fn error_and_jacobian(
        &self,
        q: &[f64],
        target: &Pose,
        p_target: &Vector3<f64>,
    ) -> (DVector<f64>, DMatrix<f64>) {
        let (pose, moved) = self.calibrated_pose(q);
        let p = pose.transform(&self.tool);
        let w = self.orientation_weight_mm;
        let dr = rotation_vector(&(target.rotation * pose.rotation.transpose()));
        let e = DVector::from_column_slice(&[
            p_target.x - p.x,
            p_target.y - p.y,
            p_target.z - p.z,
            w * dr.x,
            w * dr.y,
            w * dr.z,
        ]);
        let frames = joint_frames(&self.calibrated, &moved);
        let mut jac = DMatrix::zeros(6, q.len());
        for (j, (axis, origin, _)) in frames.iter().enumerate() {
            let v = axis.cross(&(p - origin));
            for k in 0..3 {
                jac[(k, j)] = v[k];
                jac[(k + 3, j)] = w * axis[k];
            }
        }
        (e, jac)
    }

    /// Angle (rad) between the calibrated robot's flange orientation at `q` and `target`'s.
    fn orientation_left(&self, q: &[f64], target: &Pose) -> f64 {
        let (pose, _) = self.calibrated_pose(q);
        rotation_vector(&(target.rotation * pose.rotation.transpose())).norm()
    }

    /// The joints of `q` beyond their limits.
    fn outside_limits(&self, q: &[f64]) -> Vec<usize> {
        q.iter()
            .zip(&self.limits)
            .enumerate()
            .filter(|(_, (v, (lo, hi)))| **v < *lo || **v > *hi)
            .map(|(j, _)| j)
            .collect()
    }

    /// The corrected joints for the original target `q0` (rad).
    pub fn compensate(&self, q0: &[f64]) -> Compensated {
        let target = flange_pose(&self.nominal, q0);
        let p_target = target.transform(&self.nominal_tool);
        let mut q = q0.to_vec();
        let (mut e, mut jac) = self.error_and_jacobian(&q, &target, &p_target);
        let correction_mm = e.rows(0, 3).norm();
        let mu2 = JOINT_CHANGE_WEIGHT_MM * JOINT_CHANGE_WEIGHT_MM;
        // Levenberg–Marquardt on |e|² + μ²|q − q0|²: a step is taken only if it lowers the
        // cost, so a start near a singular pose cannot throw the joints around.
        let cost = |e: &DVector<f64>, q: &[f64]| {
            e.norm_squared() + mu2 * q.iter().zip(q0).map(|(a, b)| (a - b).powi(2)).sum::<f64>()
        };
        let mut current = cost(&e, &q);
        let (mut lambda, mut converged) = (1e-6, false);
        for _ in 0..MAX_ITERATIONS {
            let jt = jac.transpose();
            let jtj = &jt * &jac;
            let pull =
                DVector::from_iterator(q.len(), q.iter().zip(q0).map(|(a, b)| mu2 * (b - a)));
            let rhs = &jt * &e + pull;
            let scale = jtj.diagonal().max().max(1.0);
            let mut improved = false;
            while lambda < 1e12 {
                let normal = &jtj + DMatrix::identity(q.len(), q.len()) * (mu2 + lambda * scale);
                let Some(step) = normal.cholesky().map(|c| c.solve(&rhs)) else {
                    break;
                };
                let trial: Vec<f64> = q.iter().zip(step.iter()).map(|(v, s)| v + s).collect();
                let (te, tj) = self.error_and_jacobian(&trial, &target, &p_target);
                let tc = cost(&te, &trial);
                if tc <= current {
                    converged = step.norm() < STEP_TOLERANCE;
                    (q, e, jac, current, improved) = (trial, te, tj, tc, true);
                    lambda = (lambda / 3.0).max(1e-15);
                    break;
                }
                lambda *= 4.0;
            }
            if !improved {
                converged = true;
            }
            if converged {
                break;
            }
        }
        let outside_limits = self.outside_limits(&q);
        Compensated {
            dq: q.iter().zip(q0).map(|(a, b)| a - b).collect(),
            residual_mm: e.rows(0, 3).norm(),
            orientation_residual_deg: self.orientation_left(&q, &target).to_degrees(),
            correction_mm,
            outside_limits,
            converged,
            q,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::rng::Rng;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4};

    fn compensator(errors: JointErrors) -> Compensator {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let truth = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
        Compensator {
            nominal: links_of(&nominal),
            calibrated: links_of(&truth),
            errors,
            tool: Vector3::new(1.5, -2.0, 35.0),
            nominal_tool: Vector3::new(1.5, -2.0, 35.0),
            orientation_weight_mm: ORIENTATION_WEIGHT_MM,
            limits: nominal
                .joints
                .iter()
                .map(|j| (j.min_deg.to_radians(), j.max_deg.to_radians()))
                .collect(),
        }
    }

    #[test]
    fn the_corrected_joints_put_the_calibrated_arm_where_the_nominal_one_was_meant_to_be() {
        let errors = JointErrors {
            compliance: vec![(1, 1e-3), (2, -5e-4)],
            harmonic: Vec::new(),
        };
        let c = compensator(errors);
        let mut rng = Rng::new(3);
        let mut exact = 0;
        for _ in 0..200 {
            let q0: Vec<f64> = c
                .limits
                .iter()
                .map(|(lo, hi)| rng.range(0.7 * lo, 0.7 * hi))
                .collect();
            let out = c.compensate(&q0);
            assert!(out.converged, "{q0:?} {out:?}");
            assert!(
                out.correction_mm > 0.1,
                "Table IV differs from nominal: {}",
                out.correction_mm
            );
            let (pose, _) = c.calibrated_pose(&out.q);
            let intended = flange_pose(&c.nominal, &q0).transform(&c.nominal_tool);
            let miss = (pose.transform(&c.tool) - intended).norm();
            assert!((miss - out.residual_mm).abs() < 1e-12);
            // Exact, but for a hair left near a singular pose.
            assert!(out.residual_mm < 1e-3, "{q0:?} {out:?}");
            // No farther than the linear step: the error over the arm's weakest direction
            // (a few degrees, more where the arm folds near a singular pose).
            let largest = out.dq.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            let target = flange_pose(&c.nominal, &q0);
            let (e0, jac) = c.error_and_jacobian(&q0, &target, &target.transform(&c.nominal_tool));
            let weakest = jac.svd(false, false).singular_values.min();
            assert!(
                largest <= 2.0 * e0.norm() / weakest,
                "{largest} rad: {q0:?}"
            );
            if out.residual_mm < 1e-6 && out.orientation_residual_deg < 1e-3 {
                exact += 1;
            }
        }
        assert!(exact >= 190, "only {exact} of 200 targets met exactly");
    }

    #[test]
    fn with_the_orientation_free_the_point_is_met_with_the_least_joint_motion() {
        let mut free = compensator(JointErrors::default());
        free.orientation_weight_mm = 0.0;
        let kept = compensator(JointErrors::default());
        let mut rng = Rng::new(5);
        let (mut moved_free, mut moved_kept) = (0.0, 0.0);
        for _ in 0..200 {
            let q0: Vec<f64> = free
                .limits
                .iter()
                .map(|(lo, hi)| rng.range(0.7 * lo, 0.7 * hi))
                .collect();
            let a = free.compensate(&q0);
            assert!(a.converged && a.residual_mm < 1e-6, "{q0:?} {a:?}");
            moved_free += a.dq.iter().map(|d| d * d).sum::<f64>();
            moved_kept += kept.compensate(&q0).dq.iter().map(|d| d * d).sum::<f64>();
        }
        assert!(moved_free < moved_kept, "{moved_free} vs {moved_kept}");
    }

    #[test]
    fn a_target_pushed_past_a_limit_is_reported_not_clipped() {
        let mut c = compensator(JointErrors::default());
        let q0 = vec![0.3, -0.5, 0.4, 0.2, 0.9, 0.1];
        let exact = c.compensate(&q0);
        // A limit of joint 2 between the original and the corrected angle.
        let mid = 0.5 * (q0[1] + exact.q[1]);
        c.limits[1] = if exact.q[1] > q0[1] {
            (q0[1] - 1.0, mid)
        } else {
            (mid, q0[1] + 1.0)
        };
        let out = c.compensate(&q0);
        assert_eq!(out.outside_limits, vec![1]);
        assert_eq!(out.q, exact.q, "the corrected value is kept");
    }
}

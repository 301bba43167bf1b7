//! The true position error of a calibrated robot, where the truth is known: a simulated
//! cell's log carries its hidden true arm, anchor and cable point, and `--synthetic` makes
//! its own. The fit never sees it; it is only the yardstick of how good a calibration is
//! at poses it never measured.
//!
//! One cable length cannot see a turn of the whole cell about the first joint's axis or a
//! shift along it (the anchor absorbs both), so the calibrated arm is first placed in the
//! true base frame by the turn and the lift that fit it best to the truth over the test
//! poses (least squares: the lift is the mean height difference, the turn a plane
//! Procrustes rotation). Nothing else is aligned, so the figure holds every error the
//! cable could have seen. The nominal robot needs no placement: its frame is the base
//! frame by definition.

use cablecal_log::records::SimTruth;
use cablecal_model::joint_error::JointErrors;
use cablecal_model::kinematics::{Link, flange_pose, links_of};
use cablecal_model::rng::Rng;
use cablecal_model::robot::RobotFile;
use nalgebra::{Rotation3, Vector3};

/// Random poses the error is taken over.
pub const POSES: usize = 1000;

/// Seed of those poses: the same poses for every calibration of the same robot.
const SEED: u64 = 0x7275_7468;

/// The hidden truth of a simulated cell: the arm and its cable point (the true anchor is not
/// needed, since the placement it would give is fitted).
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// The arm as it really is, with its joint errors (compliance, harmonics).
    pub robot: RobotFile,
    /// The true cable attachment point, flange frame, mm.
    pub tool_mm: [f64; 3],
}

/// The true position error of the cable point over [`POSES`] random poses within the
/// joint limits, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueError {
    pub rmse_mm: f64,
    pub max_mm: f64,
}

/// An arm as a model predicts it: its links, joint errors and cable point.
struct Arm {
    links: Vec<Link>,
    errors: JointErrors,
    tool: Vector3<f64>,
}

impl Arm {
    fn of(robot: &RobotFile, tool: [f64; 3]) -> Arm {
        Arm {
            links: links_of(robot),
            errors: JointErrors::of_robot(robot),
            tool: Vector3::from(tool),
        }
    }

    /// The cable point at encoder angles `q` (radians), in the arm's base frame.
    fn point(&self, nominal: &[Link], q: &[f64]) -> Vector3<f64> {
        let moved = if self.errors.is_empty() {
            q.to_vec()
        } else {
            self.errors.apply(nominal, q)
        };
        flange_pose(&self.links, &moved).transform(&self.tool)
    }
}

/// Random joint vectors (radians) uniformly within the robot's limits.
fn poses(robot: &RobotFile) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(SEED);
    (0..POSES)
        .map(|_| {
            robot
                .joints
                .iter()
                .map(|j| rng.range(j.min_deg, j.max_deg).to_radians())
                .collect()
        })
        .collect()
}

/// The turn about the base z axis and the lift along it that take the points `model` closest
/// to `truth` (least squares), as a map of a model point.
fn best_placement(model: &[Vector3<f64>], truth: &[Vector3<f64>]) -> (Rotation3<f64>, f64) {
    let n = model.len().max(1) as f64;
    let lift = model.iter().zip(truth).map(|(p, t)| t.z - p.z).sum::<f64>() / n;
    let (cross, dot) = model.iter().zip(truth).fold((0.0, 0.0), |(c, d), (p, t)| {
        (c + p.x * t.y - p.y * t.x, d + p.x * t.x + p.y * t.y)
    });
    (
        Rotation3::from_axis_angle(&Vector3::z_axis(), cross.atan2(dot)),
        lift,
    )
}

impl Truth {
    /// The truth a simulated log carries; the error names what does not parse.
    pub fn of_record(record: &SimTruth) -> Result<Truth, String> {
        let robot = RobotFile::parse(&record.robot_toml, "the log's simulated true arm")
            .map_err(|e| e.to_string())?;
        Ok(Truth {
            robot,
            tool_mm: record.tool_mm,
        })
    }

    /// The cable points of `model` (its own cable point) and of the truth at the test poses.
    fn points(
        &self,
        model: &RobotFile,
        nominal: &RobotFile,
    ) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let truth = Arm::of(&self.robot, self.tool_mm);
        let arm = Arm::of(model, model.cable.tool_mm);
        let (true_links, nominal_links) = (links_of(&self.robot), links_of(nominal));
        poses(&self.robot)
            .iter()
            .map(|q| (arm.point(&nominal_links, q), truth.point(&true_links, q)))
            .unzip()
    }

    /// The error of `model`'s points placed by `place` against the truth's.
    fn error_of(
        model: &[Vector3<f64>],
        truth: &[Vector3<f64>],
        place: &dyn Fn(Vector3<f64>) -> Vector3<f64>,
    ) -> TrueError {
        let (mut sq, mut max) = (0.0, 0.0f64);
        for (p, t) in model.iter().zip(truth) {
            let miss = (place(*p) - t).norm();
            sq += miss * miss;
            max = max.max(miss);
        }
        TrueError {
            rmse_mm: (sq / model.len().max(1) as f64).sqrt(),
            max_mm: max,
        }
    }

    /// The calibrated robot's error: `calibrated` (its cable point in `cable.tool_mm`,
    /// joint errors from `nominal`'s lever arms as the calibration model takes them),
    /// placed by the turn and lift that fit it best.
    pub fn calibrated_error(&self, calibrated: &RobotFile, nominal: &RobotFile) -> TrueError {
        let (model, truth) = self.points(calibrated, nominal);
        let (turn, lift) = best_placement(&model, &truth);
        Self::error_of(&model, &truth, &|p| turn * p + Vector3::z() * lift)
    }

    /// The nominal robot's error, with the cable point it was given.
    pub fn nominal_error(&self, nominal: &RobotFile) -> TrueError {
        let (model, truth) = self.points(nominal, nominal);
        Self::error_of(&model, &truth, &|p| p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4};

    fn truth() -> Truth {
        Truth {
            robot: RobotFile::parse(IRB120_TABLE4, "t").unwrap(),
            tool_mm: [1.5, -2.0, 35.0],
        }
    }

    #[test]
    fn the_truth_itself_has_no_error_however_the_cell_is_turned() {
        let t = truth();
        let mut same = t.robot.clone();
        same.cable.tool_mm = t.tool_mm;
        let e = t.calibrated_error(&same, &same);
        assert!(e.max_mm < 1e-9, "{e:?}");
        // The same arm turned by 10 degrees about the base axis and lifted 5 mm is the same
        // calibration; moved along x it is not.
        same.joints[0].theta_deg -= 10.0;
        same.joints[0].d_mm += 5.0;
        let e = t.calibrated_error(&same, &same);
        assert!(e.max_mm < 1e-9, "{e:?}");
        same.joints[0].a_mm += 0.5;
        let e = t.calibrated_error(&same, &same);
        assert!(e.rmse_mm > 0.1, "{e:?}");
    }

    #[test]
    fn the_nominal_robot_is_off_by_the_differences_of_table_one_and_four() {
        let t = truth();
        let mut nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        nominal.cable.tool_mm = t.tool_mm;
        let e = t.nominal_error(&nominal);
        assert!(e.rmse_mm > 0.3 && e.rmse_mm < 20.0, "{e:?}");
        assert!(e.max_mm >= e.rmse_mm);
    }
}

//! The true position error of a calibrated robot, where the truth is known: a simulated
//! cell's log carries its hidden true arm, anchor and cable point, and `--synthetic` makes
//! its own. The fit never sees it; it is only the yardstick of how good a calibration is
//! at poses it never measured.
//!
//! One cable length cannot see a turn of the whole cell about the first joint's axis or a
//! shift along it (the anchor absorbs both), so the calibrated arm is first placed in the
//! true base frame by the turn and the lift that take its anchor onto the true one. The
//! nominal robot needs no placement: its frame is the base frame by definition.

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

/// The hidden truth of a simulated cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// The arm as it really is, with its joint errors (compliance, harmonics).
    pub robot: RobotFile,
    /// The true cable anchor, base frame, mm.
    pub anchor_mm: [f64; 3],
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

impl Truth {
    /// The truth a simulated log carries; the error names what does not parse.
    pub fn of_record(record: &SimTruth) -> Result<Truth, String> {
        let robot = RobotFile::parse(&record.robot_toml, "the log's simulated true arm")
            .map_err(|e| e.to_string())?;
        Ok(Truth {
            robot,
            anchor_mm: record.anchor_mm,
            tool_mm: record.tool_mm,
        })
    }

    /// The error of `model` (its own cable point) against the truth, after `place` takes
    /// the model's base frame into the true one.
    fn error_of(
        &self,
        model: &RobotFile,
        nominal: &RobotFile,
        place: &dyn Fn(Vector3<f64>) -> Vector3<f64>,
    ) -> TrueError {
        let truth = Arm::of(&self.robot, self.tool_mm);
        let arm = Arm::of(model, model.cable.tool_mm);
        let true_links = links_of(&self.robot);
        let nominal_links = links_of(nominal);
        let (mut sq, mut max) = (0.0, 0.0f64);
        let qs = poses(&self.robot);
        for q in &qs {
            let miss = (place(arm.point(&nominal_links, q)) - truth.point(&true_links, q)).norm();
            sq += miss * miss;
            max = max.max(miss);
        }
        TrueError {
            rmse_mm: (sq / qs.len() as f64).sqrt(),
            max_mm: max,
        }
    }

    /// The calibrated robot's error: `calibrated` (its cable point in `cable.tool_mm`) with
    /// its anchor estimate `anchor`, placed by the turn and lift the anchor shows.
    pub fn calibrated_error(
        &self,
        calibrated: &RobotFile,
        nominal: &RobotFile,
        anchor: Vector3<f64>,
    ) -> TrueError {
        let truth = Vector3::from(self.anchor_mm);
        let turn = truth.y.atan2(truth.x) - anchor.y.atan2(anchor.x);
        let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), turn);
        let lift = truth.z - anchor.z;
        self.error_of(calibrated, nominal, &|p| rotation * p + Vector3::z() * lift)
    }

    /// The nominal robot's error, with the cable point it was given.
    pub fn nominal_error(&self, nominal: &RobotFile) -> TrueError {
        self.error_of(nominal, nominal, &|p| p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4};

    fn truth() -> Truth {
        Truth {
            robot: RobotFile::parse(IRB120_TABLE4, "t").unwrap(),
            anchor_mm: [420.0, -380.0, 12.0],
            tool_mm: [1.5, -2.0, 35.0],
        }
    }

    #[test]
    fn the_truth_itself_has_no_error_however_the_cell_is_turned() {
        let t = truth();
        let mut same = t.robot.clone();
        same.cable.tool_mm = t.tool_mm;
        let e = t.calibrated_error(&same, &same, Vector3::from(t.anchor_mm));
        assert!(e.max_mm < 1e-9, "{e:?}");
        // The same arm turned by 10 degrees about the base axis and lifted 5 mm, with its
        // anchor turned and lifted alike, is the same calibration.
        let turn = 10f64.to_radians();
        same.joints[0].theta_deg -= 10.0;
        same.joints[0].d_mm += 5.0;
        let a = Rotation3::from_axis_angle(&Vector3::z_axis(), -turn) * Vector3::from(t.anchor_mm)
            + Vector3::z() * 5.0;
        let e = t.calibrated_error(&same, &same, a);
        assert!(e.max_mm < 1e-9, "{e:?}");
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

//! The simulated robot's true geometry: the kinematics it really follows (by default the
//! paper's Table IV, while its controller believes the nominal Table I), the true cable
//! anchor and attachment point, and so the true cable length at any joint angles.

use crate::error::KeyError;
use cablecal_model::joint_error::JointErrors;
use cablecal_model::kinematics::links_of;
use cablecal_model::kinematics::{Link, flange_pose};
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
use nalgebra::Vector3;

/// What the simulated robot really is.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueRobot {
    pub robot: RobotFile,
    links: Vec<Link>,
    /// Joint errors (gravity compliance, harmonics) from the robot file's joint entries.
    errors: JointErrors,
    pub anchor: Vector3<f64>,
    pub tool: Vector3<f64>,
}

impl TrueRobot {
    /// `which` is "table4", "nominal" or a robot file path.
    pub fn load(which: &str, anchor: [f64; 3], tool: [f64; 3]) -> Result<TrueRobot, KeyError> {
        let robot = match which {
            "table4" => RobotFile::parse(IRB120_TABLE4, "built-in table4"),
            "nominal" => RobotFile::parse(IRB120_NOMINAL, "built-in nominal"),
            path => RobotFile::load(std::path::Path::new(path)),
        }
        .map_err(|e| format!("[sim] true_robot: {e}"))?;
        Ok(Self::of(robot, anchor, tool))
    }

    /// The true robot `robot` (with any joint errors its file gives).
    pub fn of(robot: RobotFile, anchor: [f64; 3], tool: [f64; 3]) -> TrueRobot {
        TrueRobot {
            links: links_of(&robot),
            errors: JointErrors::of_robot(&robot),
            robot,
            anchor: Vector3::from(anchor),
            tool: Vector3::from(tool),
        }
    }

    /// The link angles (radians) of the arm when its encoders read `q_deg`.
    fn link_angles(&self, q_deg: &[f64]) -> Vec<f64> {
        let q: Vec<f64> = q_deg.iter().map(|v| v.to_radians()).collect();
        if self.errors.is_empty() {
            q
        } else {
            self.errors.apply(&self.links, &q)
        }
    }

    /// The true cable attachment point (base frame, mm) at joint angles in degrees.
    pub fn tool_point(&self, q_deg: &[f64]) -> Vector3<f64> {
        flange_pose(&self.links, &self.link_angles(q_deg)).transform(&self.tool)
    }

    /// The true flange origin (base frame, mm) at joint angles in degrees.
    pub fn flange(&self, q_deg: &[f64]) -> Vector3<f64> {
        flange_pose(&self.links, &self.link_angles(q_deg)).origin
    }

    /// The true anchor-to-attachment distance, mm.
    pub fn cable_length(&self, q_deg: &[f64]) -> f64 {
        (self.tool_point(q_deg) - self.anchor).norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table4_differs_from_nominal_by_about_a_millimetre() {
        let t4 = TrueRobot::load("table4", [400.0, -400.0, 0.0], [0.0; 3]).unwrap();
        let nom = TrueRobot::load("nominal", [400.0, -400.0, 0.0], [0.0; 3]).unwrap();
        let q = [10.0, 20.0, -15.0, 30.0, 40.0, 50.0];
        let d = (t4.flange(&q) - nom.flange(&q)).norm();
        assert!(d > 0.1 && d < 20.0, "{d}");
        assert!(
            TrueRobot::load("/nonexistent.toml", [0.0; 3], [0.0; 3])
                .unwrap_err()
                .to_string()
                .contains("true_robot")
        );
    }
}

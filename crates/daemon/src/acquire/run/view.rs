//! The run as Foxglove shows it: the robot moving (`/joint_states`, `/tf`), the cable from
//! its anchor to the attachment point and the planned poses (`/scene`), the robot itself
//! (`/robot_description`) and the run's warnings (`/log`). Built from the nominal model at
//! the recorded joints: a picture of what was measured, not a calibration.
//!
//! Pure: the run loop hands in times and joint angles and writes what comes back. The
//! frame names are the URDF's (`cablecal_export::urdf`), so Foxglove's URDF layer moves
//! the robot from `/tf`.

use cablecal_export::frames::chain_edges;
use cablecal_export::urdf::urdf;
use cablecal_log::foxglove::{
    Color, FrameTransform, FrameTransforms, JointState, JointStates, LinePrimitive, Pose,
    Quaternion, RobotDescription, SceneEntity, SceneUpdate, SpherePrimitive, Time, Vector3,
};
use cablecal_model::kinematics::{Link, flange_pose, links_of};
use cablecal_model::robot::RobotFile;
use nalgebra::{Matrix4, Rotation3, UnitQuaternion};

const BASE: &str = "base_link";
const CABLE: Color = Color {
    r: 1.0,
    g: 0.55,
    b: 0.0,
    a: 1.0,
};
const ANCHOR: Color = Color {
    r: 0.9,
    g: 0.1,
    b: 0.1,
    a: 1.0,
};
const PLANNED: Color = Color {
    r: 0.2,
    g: 0.5,
    b: 1.0,
    a: 0.6,
};

/// What the view needs of the run, fixed at its start.
#[derive(Debug, Clone)]
pub struct View {
    links: Vec<Link>,
    /// Joint names from the robot file.
    names: Vec<String>,
    robot: RobotFile,
    tool_mm: [f64; 3],
    anchor_mm: [f64; 3],
    /// Shortest interval between two updates of the moving channels, ns (`None`: off).
    every_ns: Option<u64>,
    last_ns: Option<u64>,
}

/// A transform's translation (mm to m) and rotation.
fn parts(t: &Matrix4<f64>) -> (Vector3, Quaternion) {
    let r = Rotation3::from_matrix_unchecked(t.fixed_view::<3, 3>(0, 0).into_owned());
    let q = UnitQuaternion::from_rotation_matrix(&r);
    (
        Vector3::from_mm([t[(0, 3)], t[(1, 3)], t[(2, 3)]]),
        Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    )
}

fn at(position: Vector3) -> Pose {
    Pose {
        position,
        orientation: Quaternion::IDENTITY,
    }
}

impl View {
    /// The view of `robot` with the configured cable point and anchor guess, updating the
    /// moving channels at most `rate_hz` times a second (0: never).
    pub fn new(robot: &RobotFile, tool_mm: [f64; 3], anchor_mm: [f64; 3], rate_hz: f64) -> View {
        let mut robot = robot.clone();
        robot.cable.tool_mm = tool_mm;
        robot.cable.anchor_mm = Some(anchor_mm);
        View {
            links: links_of(&robot),
            names: robot.joint_names(),
            robot,
            tool_mm,
            anchor_mm,
            every_ns: (rate_hz > 0.0).then(|| (1e9 / rate_hz) as u64),
            last_ns: None,
        }
    }

    /// Whether the moving channels are due at `t_ns` (and, if so, marks them sent).
    pub fn due(&mut self, t_ns: u64) -> bool {
        let Some(every) = self.every_ns else {
            return false;
        };
        if self
            .last_ns
            .is_some_and(|last| t_ns < last.saturating_add(every) && t_ns >= last)
        {
            return false;
        }
        self.last_ns = Some(t_ns);
        true
    }

    /// `/robot_description`: the nominal robot as URDF.
    pub fn description(&self) -> RobotDescription {
        RobotDescription::urdf(&urdf(&self.robot, "nominal"))
    }

    /// `/joint_states` at joints `q_deg`.
    pub fn joint_states(&self, t_ns: u64, q_deg: &[f64]) -> JointStates {
        JointStates {
            timestamp: Time::from_ns(t_ns),
            joints: q_deg
                .iter()
                .enumerate()
                .map(|(i, q)| JointState {
                    name: self
                        .names
                        .get(i)
                        .cloned()
                        .unwrap_or_else(|| format!("joint_{}", i + 1)),
                    position: q.to_radians(),
                })
                .collect(),
        }
    }

    /// `/tf` at joints `q_deg`: every link of the URDF chain in its parent, the flange, the
    /// cable point and the anchor.
    pub fn frames(&self, t_ns: u64, q_deg: &[f64]) -> FrameTransforms {
        let timestamp = Time::from_ns(t_ns);
        let edge = |parent: &str, child: &str, t: &Matrix4<f64>| {
            let (translation, rotation) = parts(t);
            FrameTransform {
                timestamp,
                parent_frame_id: parent.into(),
                child_frame_id: child.into(),
                translation,
                rotation,
            }
        };
        let q: Vec<f64> = q_deg.iter().map(|v| v.to_radians()).collect();
        let mut transforms: Vec<FrameTransform> = chain_edges(&self.links, &q, BASE, "")
            .iter()
            .map(|e| edge(&e.parent, &e.child, &e.transform))
            .collect();
        let [tx, ty, tz] = self.tool_mm;
        transforms.push(edge(
            "flange",
            "cable_point",
            &Matrix4::new_translation(&nalgebra::Vector3::new(tx, ty, tz)),
        ));
        let [ax, ay, az] = self.anchor_mm;
        transforms.push(edge(
            BASE,
            "cable_anchor",
            &Matrix4::new_translation(&nalgebra::Vector3::new(ax, ay, az)),
        ));
        FrameTransforms { transforms }
    }

    /// The cable point (base frame, mm) of the nominal model at `q_deg`.
    fn cable_point(&self, q_deg: &[f64]) -> [f64; 3] {
        let q: Vec<f64> = q_deg.iter().map(|v| v.to_radians()).collect();
        let p = flange_pose(&self.links, &q).transform(&nalgebra::Vector3::from(self.tool_mm));
        [p.x, p.y, p.z]
    }

    /// `/scene` entity `cable`: a line from the anchor to the cable point at `q_deg`.
    pub fn cable(&self, t_ns: u64, q_deg: &[f64]) -> SceneUpdate {
        let mut e = SceneEntity::new(Time::from_ns(t_ns), BASE, "cable");
        e.lines.push(LinePrimitive {
            kind: 0,
            pose: at(Vector3::from_mm([0.0; 3])),
            thickness: 2.0,
            scale_invariant: true,
            points: vec![
                Vector3::from_mm(self.anchor_mm),
                Vector3::from_mm(self.cable_point(q_deg)),
            ],
            color: CABLE,
            colors: Vec::new(),
            indices: Vec::new(),
        });
        SceneUpdate {
            deletions: [],
            entities: vec![e],
        }
    }

    /// `/scene` at the start: the anchor (a 20 mm sphere) and the cable point of every
    /// planned pose (8 mm spheres).
    pub fn plan(&self, t_ns: u64, poses_deg: &[Vec<f64>]) -> SceneUpdate {
        let sphere = |p: [f64; 3], d: f64, color: Color| SpherePrimitive {
            pose: at(Vector3::from_mm(p)),
            size: Vector3::from_mm([d; 3]),
            color,
        };
        let mut anchor = SceneEntity::new(Time::from_ns(t_ns), BASE, "anchor");
        anchor.spheres.push(sphere(self.anchor_mm, 20.0, ANCHOR));
        let mut plan = SceneEntity::new(Time::from_ns(t_ns), BASE, "planned_poses");
        plan.spheres = poses_deg
            .iter()
            .map(|q| sphere(self.cable_point(q), 8.0, PLANNED))
            .collect();
        SceneUpdate {
            deletions: [],
            entities: vec![anchor, plan],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::robot::IRB120_NOMINAL;

    fn view(rate: f64) -> View {
        let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        View::new(&robot, [0.0, 0.0, 30.0], [400.0, -400.0, 0.0], rate)
    }

    #[test]
    fn the_tf_chain_ends_at_the_cable_point_of_the_nominal_model() {
        let v = view(10.0);
        let q = [10.0, -20.0, 30.0, 40.0, -50.0, 60.0];
        let tf = v.frames(1, &q);
        let mut t: Matrix4<f64> = Matrix4::identity();
        for f in &tf.transforms[..tf.transforms.len() - 1] {
            let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                f.rotation.w,
                f.rotation.x,
                f.rotation.y,
                f.rotation.z,
            ));
            let p =
                nalgebra::Vector3::new(f.translation.x, f.translation.y, f.translation.z) * 1000.0;
            t *= Matrix4::new_translation(&p) * r.to_homogeneous();
        }
        let expect = v.cable_point(&q);
        for k in 0..3 {
            assert!((t[(k, 3)] - expect[k]).abs() < 1e-9, "{t} vs {expect:?}");
        }
        assert_eq!(tf.transforms.last().unwrap().child_frame_id, "cable_anchor");
    }

    #[test]
    fn moving_channels_are_decimated_to_the_rate_and_off_at_zero() {
        let mut v = view(10.0);
        let sent: Vec<u64> = (0..100)
            .map(|k| k * 4_000_000)
            .filter(|&t| v.due(t))
            .collect();
        assert_eq!(sent.len(), 4, "{sent:?}"); // 0.4 s at 10 Hz with 4 ms samples
        assert!(sent.windows(2).all(|w| w[1] - w[0] >= 100_000_000));
        let mut off = view(0.0);
        assert!(!(0..10).any(|k| off.due(k * 1_000_000_000)));
        // A clock that steps back restarts the schedule instead of going silent.
        let mut back = view(10.0);
        assert!(back.due(5_000_000_000) && back.due(1_000_000_000));
    }

    #[test]
    fn the_plan_scene_has_the_anchor_and_every_pose() {
        let v = view(10.0);
        let s = v.plan(0, &[vec![0.0; 6], vec![10.0; 6]]);
        assert_eq!(s.entities[0].spheres.len(), 1);
        assert_eq!(s.entities[1].spheres.len(), 2);
        let c = v.cable(0, &[0.0; 6]);
        assert_eq!(
            c.entities[0].lines[0].points[0],
            Vector3::from_mm([400.0, -400.0, 0.0])
        );
    }
}

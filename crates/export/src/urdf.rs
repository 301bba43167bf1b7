//! A robot file as URDF.
//!
//! Link i of the robot file maps frame i−1 to frame i by
//! `Rz(θᵢ + qᵢ) Tz(dᵢ) Tx(aᵢ) Rx(αᵢ) Ry(βᵢ)`. In the URDF, frame i−1 is link `link_{i−1}`
//! (`base_link` for frame 0), and revolute joint i (named as the robot file names it,
//! `joint_i` by default) turns about its own z axis after
//! the fixed origin `Tz(dᵢ₋₁) Tx(aᵢ₋₁) Rx(αᵢ₋₁) Ry(βᵢ₋₁) Rz(θᵢ)` (only `Rz(θ₁)` for the
//! first), so its child `link_i` is DH frame i. A fixed joint adds the last row's
//! `Tz Tx Rx Ry` up to `flange`, and fixed frames carry the cable attachment point
//! (`cable_point`, in the flange) and the cable anchor (`cable_anchor`, in the base), and
//! ROS-Industrial's `base` (in `base_link`) and `tool0` (in `flange`). The generated joint
//! names are [`cablecal_model::robot::RESERVED_JOINT_NAMES`], which a robot file may not
//! use. Any robot name is written well-formed (escaped, or in comments without `--`).
//! Metres and radians; numbers are written so they read back to the same `f64`.
//!
//! Gravity compliance and harmonic joint errors have no URDF form: a robot file that
//! carries them says so in a comment of the output, and the URDF holds the geometry only.

use cablecal_model::kinematics::{Link, links_of};
use cablecal_model::robot::{JointSpec, RobotFile};
use nalgebra::{Matrix4, Rotation3, Vector3};
use std::fmt::Write as _;

/// Millimetres per metre.
pub(crate) const MM: f64 = 1000.0;

/// A homogeneous transform's URDF `<origin>`: xyz in metres and roll-pitch-yaw (URDF's
/// fixed-axis X, Y, Z convention, `R = Rz(yaw) Ry(pitch) Rx(roll)`).
pub(crate) fn origin(t: &Matrix4<f64>) -> String {
    let r = Rotation3::from_matrix_unchecked(t.fixed_view::<3, 3>(0, 0).into_owned());
    let (roll, pitch, yaw) = r.euler_angles();
    // Adding +0.0 turns a negative zero into zero (no "-0" in the file).
    let v = |x: f64| x + 0.0;
    format!(
        "<origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>",
        v(t[(0, 3)] / MM),
        v(t[(1, 3)] / MM),
        v(t[(2, 3)] / MM),
        v(roll),
        v(pitch),
        v(yaw)
    )
}

pub(crate) fn rot(axis: Vector3<f64>, angle: f64) -> Matrix4<f64> {
    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).to_homogeneous()
}

fn translate(x: f64, y: f64, z: f64) -> Matrix4<f64> {
    Matrix4::new_translation(&Vector3::new(x, y, z))
}

/// The fixed part of a link after its joint turns: `Tz(d) Tx(a) Rx(α) Ry(β)`, mm.
fn after_joint(l: &Link) -> Matrix4<f64> {
    translate(0.0, 0.0, l.d)
        * translate(l.a, 0.0, 0.0)
        * rot(Vector3::x(), l.alpha)
        * rot(Vector3::y(), l.beta)
}

/// The fixed origin of every revolute joint of the URDF chain, in its parent link's frame
/// (mm), and the flange's in the last link's: joint i turns about its origin's z axis, so
/// link i sits at `origin_i · Rz(q_i)` in link i−1. `/tf` uses the same frames.
pub fn chain_origins(links: &[Link]) -> (Vec<Matrix4<f64>>, Matrix4<f64>) {
    let mut before = Matrix4::identity();
    let mut origins = Vec::with_capacity(links.len());
    for l in links {
        origins.push(before * rot(Vector3::z(), l.theta));
        before = after_joint(l);
    }
    (origins, before)
}

/// The rotation of `t` about z by `angle` (a joint turning), mm units unchanged.
pub fn turned(t: &Matrix4<f64>, angle: f64) -> Matrix4<f64> {
    t * rot(Vector3::z(), angle)
}

fn fixed_joint(out: &mut String, name: &str, parent: &str, child: &str, t: &Matrix4<f64>) {
    let _ = writeln!(out, "  <link name=\"{child}\"/>");
    let _ = writeln!(
        out,
        "  <joint name=\"{name}\" type=\"fixed\">\n    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>\n    {}\n  </joint>",
        origin(t)
    );
}

/// `s` with every character XML 1.0 does not allow (the control characters but tab, line
/// feed and carriage return) made a space.
fn xml_chars(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '\t' | '\n' | '\r' => c,
            c if c.is_control() => ' ',
            c => c,
        })
        .collect()
}

/// A name or any text as an XML attribute value: the five special characters escaped,
/// characters XML does not allow made spaces.
fn xml_attr(s: &str) -> String {
    xml_chars(s)
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// Any text as the body of an XML comment: one line, characters XML does not allow made
/// spaces, every run of `-` one `-` (a comment may not hold `--`), and a space after a
/// last `-` (nor end in one).
pub(crate) fn xml_comment(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in xml_chars(s).chars() {
        let c = if matches!(c, '\n' | '\r' | '\t') {
            ' '
        } else {
            c
        };
        if !(c == '-' && out.ends_with('-')) {
            out.push(c);
        }
    }
    if out.ends_with('-') {
        out.push(' ');
    }
    out
}

/// A robot name as ROS tools like it (MoveIt matches the SRDF by it): letters, digits and
/// single `_` between them, from any text (`"ABB IRB 120 (nominal)"` is
/// `"ABB_IRB_120_nominal"`); `"robot"` when nothing is left.
pub fn robot_name(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        match c.is_ascii_alphanumeric() {
            true => out.push(c),
            false if !out.is_empty() && !out.ends_with('_') => out.push('_'),
            false => {}
        }
    }
    let out = out.trim_end_matches('_');
    if out.is_empty() {
        "robot".into()
    } else {
        out.into()
    }
}

/// The colour every link is drawn in.
const MATERIAL: &str = "cablecal_link";

/// A link drawn as a cylinder from its origin to `to` (mm, in its own frame) and a
/// housing about its z axis (its joint's axis), `radius` metres thick.
fn link_with_visual(out: &mut String, name: &str, to: &Vector3<f64>, radius: f64) {
    let _ = writeln!(out, "  <link name=\"{name}\">");
    let housing = Matrix4::identity();
    let _ = writeln!(
        out,
        "    <visual>\n      {}\n      <geometry><cylinder radius=\"{}\" length=\"{}\"/></geometry>\n      <material name=\"{MATERIAL}\"/>\n    </visual>",
        origin(&housing),
        1.3 * radius,
        3.0 * radius
    );
    if to.norm() > 1.0 {
        let along = Rotation3::rotation_between(&Vector3::z(), to).unwrap_or_else(|| {
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let mut t = along.to_homogeneous();
        t.fixed_view_mut::<3, 1>(0, 3).copy_from(&(to / 2.0));
        let _ = writeln!(
            out,
            "    <visual>\n      {}\n      <geometry><cylinder radius=\"{radius}\" length=\"{}\"/></geometry>\n      <material name=\"{MATERIAL}\"/>\n    </visual>",
            origin(&t),
            to.norm() / MM
        );
    }
    out.push_str("  </link>\n");
}

/// The velocity and effort limits of a joint, in URDF units (rad/s, N m); 0 where the
/// robot file does not give them (URDF reads 0 as "no limit given").
fn limits(spec: &JointSpec) -> (f64, f64) {
    (
        spec.max_speed_deg_s.map_or(0.0, f64::to_radians),
        spec.max_effort_nm.unwrap_or(0.0),
    )
}

/// The URDF of `robot`, named `name` (any text: see [`robot_name`] for one ROS tools
/// like). Every link is drawn as a cylinder along it; `base` and `tool0` are the
/// ROS-Industrial frames (here the controller's base frame and its tool0, the flange);
/// joint limits, speeds and torques come from the robot file.
pub fn urdf(robot: &RobotFile, name: &str) -> String {
    let links = links_of(robot);
    let (origins, flange) = chain_origins(&links);
    let mut out = String::from("<?xml version=\"1.0\"?>\n");
    let _ = writeln!(
        out,
        "<!-- {}: written by cablecal from a robot file; metres and radians. -->",
        xml_comment(&robot.name)
    );
    if has_joint_errors(robot) {
        out.push_str("<!-- The robot file also carries gravity compliance or harmonic joint errors: URDF cannot express them, this file holds the geometry only. -->\n");
    }
    let _ = writeln!(out, "<robot name=\"{}\">", xml_attr(name));
    let _ = writeln!(
        out,
        "  <material name=\"{MATERIAL}\"><color rgba=\"0.93 0.45 0.1 1\"/></material>"
    );
    let reach: f64 =
        origins.iter().map(|o| translation(o).norm()).sum::<f64>() + translation(&flange).norm();
    let radius = (0.03 * reach / MM).max(0.005);
    let next = |i: usize| translation(origins.get(i).unwrap_or(&flange));
    link_with_visual(&mut out, "base_link", &next(0), radius);
    fixed_joint(
        &mut out,
        "base_link-base_fixed_joint",
        "base_link",
        "base",
        &Matrix4::identity(),
    );
    let mut parent = "base_link".to_string();
    let names = robot.joint_names();
    for (i, (o, spec)) in origins.iter().zip(&robot.joints).enumerate() {
        let child = format!("link_{}", i + 1);
        link_with_visual(&mut out, &child, &next(i + 1), radius);
        let (velocity, effort) = limits(spec);
        let _ = writeln!(
            out,
            "  <joint name=\"{}\" type=\"revolute\">\n    <parent link=\"{parent}\"/>\n    <child link=\"{child}\"/>\n    {}\n    <axis xyz=\"0 0 1\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"{effort}\" velocity=\"{velocity}\"/>\n  </joint>",
            xml_attr(&names[i]),
            origin(o),
            spec.min_deg.to_radians(),
            spec.max_deg.to_radians()
        );
        parent = child;
    }
    fixed_joint(&mut out, "flange_joint", &parent, "flange", &flange);
    fixed_joint(
        &mut out,
        "flange-tool0",
        "flange",
        "tool0",
        &Matrix4::identity(),
    );
    cable_frames(&mut out, robot);
    out.push_str("</robot>\n");
    out
}

/// The translation of a transform, mm.
fn translation(t: &Matrix4<f64>) -> Vector3<f64> {
    Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)])
}

/// The cable attachment point (in the flange) and the cable anchor (in the base).
fn cable_frames(out: &mut String, robot: &RobotFile) {
    let [tx, ty, tz] = robot.cable.tool_mm;
    fixed_joint(
        out,
        "cable_point_joint",
        "flange",
        "cable_point",
        &translate(tx, ty, tz),
    );
    if let Some([ax, ay, az]) = robot.cable.anchor_mm {
        fixed_joint(
            out,
            "cable_anchor_joint",
            "base_link",
            "cable_anchor",
            &translate(ax, ay, az),
        );
    }
}

fn has_joint_errors(robot: &RobotFile) -> bool {
    robot.joints.iter().any(|j| {
        j.compliance_mdeg_per_m != 0.0
            || j.harmonic_sin_deg != 0.0
            || j.harmonic_cos_deg != 0.0
            || !j.harmonics_deg.is_empty()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::kinematics::flange_pose;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4};

    /// Reads the origins back from the URDF text and chains them with the joint angles,
    /// as a URDF reader would (a deliberately naive reader: one attribute per origin).
    fn chain(text: &str, q: &[f64], upto: &str) -> Matrix4<f64> {
        let mut t = Matrix4::identity();
        let mut k = 0;
        for block in text.split("<joint ").skip(1) {
            let attr = |key: &str| -> Vec<f64> {
                let at = block.find(&format!("{key}=\"")).unwrap() + key.len() + 2;
                let end = at + block[at..].find('"').unwrap();
                block[at..end]
                    .split(' ')
                    .map(|v| v.parse().unwrap())
                    .collect()
            };
            let (xyz, rpy) = (attr("xyz"), attr("rpy"));
            let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).to_homogeneous();
            t = t * translate(xyz[0] * MM, xyz[1] * MM, xyz[2] * MM) * r;
            if block.contains("type=\"revolute\"") {
                t *= rot(Vector3::z(), q[k]);
                k += 1;
            }
            if block.contains(&format!("<child link=\"{upto}\"/>")) {
                break;
            }
        }
        t
    }

    #[test]
    fn the_urdf_chain_is_the_robot_files_forward_kinematics() {
        for text in [IRB120_NOMINAL, IRB120_TABLE4] {
            let mut robot = RobotFile::parse(text, "r").unwrap();
            robot.cable.tool_mm = [1.5, -2.0, 35.0];
            robot.joints[1].beta_deg = 0.3;
            let doc = urdf(&robot, "irb120");
            let links = links_of(&robot);
            for q in [[0.0; 6], [0.3, -0.7, 0.9, 1.2, -0.4, 2.0]] {
                let pose = flange_pose(&links, &q);
                let t = chain(&doc, &q, "cable_point");
                let p = pose.transform(&Vector3::new(1.5, -2.0, 35.0));
                let got = Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]);
                assert!((got - p).norm() < 1e-9, "{got} vs {p}");
            }
        }
    }

    #[test]
    fn limits_anchor_and_a_warning_about_joint_errors_are_written() {
        let mut robot = RobotFile::parse(IRB120_NOMINAL, "r").unwrap();
        robot.cable.anchor_mm = Some([400.0, -300.0, 10.0]);
        let doc = urdf(&robot, "a<b");
        assert!(doc.contains("<robot name=\"a&lt;b\">"));
        assert!(doc.contains(&format!("lower=\"{}\"", (-165f64).to_radians())));
        assert!(
            doc.contains("<origin xyz=\"0.4 -0.3 0.01\" rpy=\"0 0 0\"/>"),
            "{doc}"
        );
        assert!(!doc.contains("cannot express"));
        robot.joints[1].compliance_mdeg_per_m = 20.0;
        assert!(urdf(&robot, "r").contains("cannot express"));
    }
}

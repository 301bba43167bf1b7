//! A calibration written into the user's own URDF (`calibrate --output-urdf FILE
//! --urdf-template TEMPLATE`): the origins of the arm's joints are replaced; everything
//! else (meshes, materials, limits, extra links and joints, comments) is kept byte for byte.
//!
//! A template may place its link frames differently from the robot file's DH frames, as
//! most support packages do. Link k of the template is tied to DH link k by a fixed
//! transform `C_k`, found at zero angles and checked at other angles: the template must
//! describe the nominal robot (the same joints, zeros and directions), or it is refused.
//! The calibrated origin of joint k is then `O'_k = F⁻¹ C_{k-1}⁻¹ B'_k C_k`, with `B'_k` the
//! calibrated DH origin and `F` the template's fixed joints between joint k−1's child link
//! and joint k's parent link. The fixed joints hanging off the last link (flange, tool0)
//! take the calibrated flange the same way. Joint 1's parent link is the robot's base.

use crate::urdf::{MM, chain_origins, origin, rot, xml_comment};
use cablecal_model::kinematics::links_of;
use cablecal_model::robot::RobotFile;
use nalgebra::{Matrix4, Rotation3, Vector3};
use std::collections::HashMap;
use std::ops::Range;

/// Positions agree within this, mm, and orientations within [`ANGLE_TOLERANCE`], rad,
/// for a template to be taken as the nominal robot.
const POSITION_TOLERANCE_MM: f64 = 0.1;
const ANGLE_TOLERANCE: f64 = 2e-4;

/// A template that cannot take the calibration: why, naming the joint or attribute.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct TemplateError(pub String);

fn fail<T>(message: impl Into<String>) -> Result<T, TemplateError> {
    Err(TemplateError(message.into()))
}

/// One `<joint>` of the template.
#[derive(Debug, Clone)]
struct Joint {
    name: String,
    kind: String,
    parent: String,
    child: String,
    /// Its origin, mm.
    origin: Matrix4<f64>,
    /// The unit axis (URDF's default is x).
    axis: Vector3<f64>,
    /// Where its `<origin>` element is, if it has one.
    origin_at: Option<Range<usize>>,
    /// Where its closing tag starts (an origin is put there when there is none).
    end_tag: usize,
}

impl Joint {
    fn movable(&self) -> bool {
        matches!(self.kind.as_str(), "revolute" | "continuous")
    }
}

/// The numbers of attribute `key` of `node` (`default` when it is absent).
fn numbers(node: roxmltree::Node, key: &str, default: [f64; 3]) -> Result<[f64; 3], TemplateError> {
    let Some(text) = node.attribute(key) else {
        return Ok(default);
    };
    let v: Vec<f64> = text
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|_| {
            TemplateError(format!(
                "line {}: {key}=\"{text}\" is not three numbers",
                line_of(node)
            ))
        })?;
    match v[..] {
        [a, b, c] if v.iter().all(|x| x.is_finite()) => Ok([a, b, c]),
        _ => fail(format!(
            "line {}: {key}=\"{text}\" is not three finite numbers",
            line_of(node)
        )),
    }
}

fn line_of(node: roxmltree::Node) -> u32 {
    node.document().text_pos_at(node.range().start).row
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(tag))
}

/// A joint element read.
fn joint_of(node: roxmltree::Node) -> Result<Joint, TemplateError> {
    let line = line_of(node);
    let attr = |n: Option<roxmltree::Node>, what: &str| {
        n.and_then(|n| n.attribute("link"))
            .map(str::to_string)
            .ok_or_else(|| TemplateError(format!("line {line}: a joint without its {what} link")))
    };
    let origin = child(node, "origin");
    let (xyz, rpy) = match origin {
        Some(o) => (numbers(o, "xyz", [0.0; 3])?, numbers(o, "rpy", [0.0; 3])?),
        None => ([0.0; 3], [0.0; 3]),
    };
    let axis = match child(node, "axis") {
        Some(a) => Vector3::from(numbers(a, "xyz", [1.0, 0.0, 0.0])?),
        None => Vector3::x(),
    };
    if axis.norm() < 1e-9 {
        return fail(format!("line {line}: a joint axis of length zero"));
    }
    let end = node.range().end;
    let end_tag = node.document().input_text()[..end]
        .rfind("</")
        .unwrap_or(end);
    Ok(Joint {
        name: node.attribute("name").unwrap_or_default().to_string(),
        kind: node.attribute("type").unwrap_or_default().to_string(),
        parent: attr(child(node, "parent"), "parent")?,
        child: attr(child(node, "child"), "child")?,
        origin: Matrix4::new_translation(&(Vector3::from(xyz) * MM))
            * Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).to_homogeneous(),
        axis: axis.normalize(),
        origin_at: origin.map(|o| o.range()),
        end_tag,
    })
}

/// The template's arm: its movable joints in chain order (exactly `n`, one per depth) and,
/// before each, the product of the fixed joints from the previous one's child link.
struct Arm {
    joints: Vec<Joint>,
    movable: Vec<usize>,
    fixed_before: Vec<Matrix4<f64>>,
}

/// The arm of `joints`: `n` movable joints, each below the one before.
fn arm_of(joints: Vec<Joint>, n: usize) -> Result<Arm, TemplateError> {
    let by_child: HashMap<&str, usize> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.child.as_str(), i))
        .collect();
    // The joints above joint i, nearest first.
    let above = |i: usize| {
        let mut out = Vec::new();
        let mut link = joints[i].parent.as_str();
        while let Some(&k) = by_child.get(link) {
            if out.contains(&k) || k == i {
                return Err(TemplateError(format!(
                    "the links above joint {} form a loop",
                    joints[i].name
                )));
            }
            out.push(k);
            link = joints[k].parent.as_str();
        }
        Ok(out)
    };
    let mut at_depth: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, _) in joints.iter().enumerate().filter(|(_, j)| j.movable()) {
        let depth = above(i)?.iter().filter(|&&k| joints[k].movable()).count();
        if depth < n {
            at_depth[depth].push(i);
        }
    }
    let movable = one_per_depth(&joints, &at_depth, n)?;
    let mut fixed_before = vec![Matrix4::identity()];
    for w in movable.windows(2) {
        let mut f = Matrix4::identity();
        for k in above(w[1])? {
            if k == w[0] {
                break;
            }
            f = joints[k].origin * f;
        }
        fixed_before.push(f);
    }
    Ok(Arm {
        joints,
        movable,
        fixed_before,
    })
}

/// The movable joint at each depth of the chain: exactly one each, else the template has
/// too few joints or branches.
fn one_per_depth(
    joints: &[Joint],
    at_depth: &[Vec<usize>],
    n: usize,
) -> Result<Vec<usize>, TemplateError> {
    let mut movable = Vec::with_capacity(n);
    for (depth, found) in at_depth.iter().enumerate() {
        match found[..] {
            [one] => movable.push(one),
            [] => {
                return fail(format!(
                    "the template has {depth} revolute joints in a chain, the robot file {n}"
                ));
            }
            _ => {
                return fail(format!(
                    "the template branches: joints {} are all arm joint {}",
                    names(joints, found),
                    depth + 1
                ));
            }
        }
    }
    Ok(movable)
}

fn names(joints: &[Joint], which: &[usize]) -> String {
    which
        .iter()
        .map(|&i| joints[i].name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The template's link frames at joints `q` (rad) in the frame of joint 1's parent.
fn template_frames(arm: &Arm, q: &[f64]) -> Vec<Matrix4<f64>> {
    let mut t = Matrix4::identity();
    arm.movable
        .iter()
        .zip(&arm.fixed_before)
        .zip(q)
        .map(|((&i, f), q)| {
            let j = &arm.joints[i];
            t = t * f * j.origin * rot(j.axis, *q);
            t
        })
        .collect()
}

/// The DH link frames of `origins` at joints `q`.
fn dh_frames(origins: &[Matrix4<f64>], q: &[f64]) -> Vec<Matrix4<f64>> {
    let mut t = Matrix4::identity();
    origins
        .iter()
        .zip(q)
        .map(|(o, q)| {
            t = t * o * rot(Vector3::z(), *q);
            t
        })
        .collect()
}

/// How far apart two transforms are: (mm, rad).
fn apart(a: &Matrix4<f64>, b: &Matrix4<f64>) -> (f64, f64) {
    let d = a.try_inverse().unwrap_or_else(Matrix4::identity) * b;
    // The angle from ‖R − I‖ = 2√2 sin(θ/2): no arccosine of a trace a hair above 3.
    let off = (d.fixed_view::<3, 3>(0, 0) - nalgebra::Matrix3::identity()).norm();
    let angle = 2.0 * (off / (2.0 * std::f64::consts::SQRT_2)).min(1.0).asin();
    (Vector3::new(d[(0, 3)], d[(1, 3)], d[(2, 3)]).norm(), angle)
}

/// `C_k` of every link, after checking at several joint vectors that the template moves
/// as the nominal DH chain does.
fn link_ties(arm: &Arm, nominal: &[Matrix4<f64>]) -> Result<Vec<Matrix4<f64>>, TemplateError> {
    let n = nominal.len();
    let zero = vec![0.0; n];
    let (ours, theirs) = (dh_frames(nominal, &zero), template_frames(arm, &zero));
    let ties: Vec<Matrix4<f64>> = ours
        .iter()
        .zip(&theirs)
        .map(|(o, t)| o.try_inverse().unwrap_or_else(Matrix4::identity) * t)
        .collect();
    for step in [0.7, -1.3, 2.1] {
        let q: Vec<f64> = (0..n).map(|k| step * (0.4 + 0.15 * k as f64)).collect();
        let (ours, theirs) = (dh_frames(nominal, &q), template_frames(arm, &q));
        for k in 0..n {
            let (mm, rad) = apart(&(ours[k] * ties[k]), &theirs[k]);
            if mm > POSITION_TOLERANCE_MM || rad > ANGLE_TOLERANCE {
                let name = &arm.joints[arm.movable[k]].name;
                return fail(format!(
                    "joint {name} of the template does not move as joint {} of the nominal robot file ({mm:.3} mm, {:.4} deg apart at other angles): the template must describe the nominal robot, with the controller's zeros and directions",
                    k + 1,
                    rad.to_degrees()
                ));
            }
        }
    }
    Ok(ties)
}

/// `template` with the arm's joint origins (and the fixed joints hanging off its last link)
/// moved from `nominal` to `calibrated`.
pub fn calibrated_template(
    template: &str,
    nominal: &RobotFile,
    calibrated: &RobotFile,
) -> Result<String, TemplateError> {
    let doc =
        roxmltree::Document::parse(template).map_err(|e| TemplateError(format!("not XML: {e}")))?;
    let joints: Vec<Joint> = doc
        .root_element()
        .children()
        .filter(|c| c.has_tag_name("joint"))
        .map(joint_of)
        .collect::<Result<_, _>>()?;
    let (nominal_links, calibrated_links) = (links_of(nominal), links_of(calibrated));
    let arm = arm_of(joints, nominal_links.len())?;
    let (b_nom, flange_nom) = chain_origins(&nominal_links);
    let (b_cal, flange_cal) = chain_origins(&calibrated_links);
    let ties = link_ties(&arm, &b_nom)?;
    let inv = |m: &Matrix4<f64>| m.try_inverse().unwrap_or_else(Matrix4::identity);
    let mut edits: Vec<(Range<usize>, String)> = Vec::new();
    let mut before = Matrix4::identity();
    for (k, &i) in arm.movable.iter().enumerate() {
        let new = inv(&arm.fixed_before[k]) * inv(&before) * b_cal[k] * ties[k];
        edits.push(origin_edit(&arm.joints[i], &new));
        before = ties[k];
    }
    // The fixed joints on the last link: G' = C⁻¹ A' A⁻¹ C G.
    let last = &arm.joints[*arm.movable.last().unwrap_or(&0)].child;
    let c = ties.last().copied().unwrap_or_else(Matrix4::identity);
    let moved = inv(&c) * flange_cal * inv(&flange_nom) * c;
    for j in arm
        .joints
        .iter()
        .filter(|j| &j.parent == last && !j.movable())
    {
        edits.push(origin_edit(j, &(moved * j.origin)));
    }
    Ok(spliced(template, edits, &calibrated.name))
}

/// The edit that gives joint `j` the origin `t`.
fn origin_edit(j: &Joint, t: &Matrix4<f64>) -> (Range<usize>, String) {
    match &j.origin_at {
        Some(r) => (r.clone(), origin(t)),
        None => (j.end_tag..j.end_tag, format!("{}\n  ", origin(t))),
    }
}

/// `text` with `edits` made and a comment saying so after the XML declaration.
fn spliced(text: &str, mut edits: Vec<(Range<usize>, String)>, robot: &str) -> String {
    let declaration = text
        .trim_start()
        .starts_with("<?xml")
        .then(|| text.find("?>").map(|e| e + 2))
        .flatten();
    let at = declaration.unwrap_or(0);
    let note = format!(
        "\n<!-- The arm's joint origins were written by cablecal for {}; the rest is the template's. -->\n",
        xml_comment(robot)
    );
    edits.push((at..at, note));
    edits.sort_by_key(|(r, _)| std::cmp::Reverse(r.start));
    let mut out = text.to_string();
    for (r, new) in edits {
        out.replace_range(r, &new);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4};
    use std::fmt::Write as _;

    /// A support-package-like URDF of `robot`: every link frame turned and shifted along
    /// its joint axis from the DH frame (`C_k`), a mesh on every link, a `world` link above
    /// the base, an adapter link between joints 3 and 4, and `tool0` on the last link at
    /// the DH flange. Returns the text and the ties.
    fn support_package(
        robot: &RobotFile,
        flip_axis_of: Option<usize>,
    ) -> (String, Vec<Matrix4<f64>>) {
        let (origins, flange) = chain_origins(&links_of(robot));
        let ties: Vec<Matrix4<f64>> = (0..origins.len())
            .map(|k| {
                let axis = Vector3::new(0.3 + k as f64, -0.5, 0.8 - 0.2 * k as f64);
                Matrix4::new_translation(&Vector3::new(0.0, 0.0, 12.0 * k as f64 - 20.0))
                    * rot(axis, 0.4 + 0.5 * k as f64)
            })
            .collect();
        let inv = |m: &Matrix4<f64>| m.try_inverse().unwrap();
        let mut out = String::from("<?xml version=\"1.0\"?>\n<robot name=\"irb120_support\">\n");
        out.push_str("  <!-- from a support package -->\n  <link name=\"world\"/>\n");
        let mesh = |out: &mut String, name: &str| {
            let _ = writeln!(
                out,
                "  <link name=\"{name}\"><visual><geometry><mesh filename=\"package://support/meshes/{name}.stl\"/></geometry></visual></link>"
            );
        };
        mesh(&mut out, "base_link");
        out.push_str("  <joint name=\"world_joint\" type=\"fixed\"><parent link=\"world\"/><child link=\"base_link\"/><origin xyz=\"1 2 3\" rpy=\"0 0 0.5\"/></joint>\n");
        let mut parent = "base_link".to_string();
        let mut before = Matrix4::identity();
        for (k, o) in origins.iter().enumerate() {
            let mut o = inv(&before) * o * ties[k];
            if k == 3 {
                // An adapter between joints 3 and 4: a fixed shift the origin makes up for.
                let shift = Matrix4::new_translation(&Vector3::new(5.0, -7.0, 9.0));
                mesh(&mut out, "adapter");
                let _ = writeln!(
                    out,
                    "  <joint name=\"adapter_joint\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"adapter\"/>{}</joint>",
                    origin(&shift)
                );
                parent = "adapter".into();
                o = inv(&shift) * o;
            }
            let child = format!("link_{}", k + 1);
            mesh(&mut out, &child);
            let mut axis = ties[k].fixed_view::<3, 3>(0, 0).transpose() * Vector3::z();
            if flip_axis_of == Some(k) {
                axis = -axis;
            }
            let _ = writeln!(
                out,
                "  <joint name=\"joint_{}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/>{}<axis xyz=\"{} {} {}\"/><limit lower=\"-3\" upper=\"3\" effort=\"10\" velocity=\"2\"/></joint>",
                k + 1,
                origin(&o),
                axis.x,
                axis.y,
                axis.z
            );
            parent = child;
            before = ties[k];
        }
        let tool = inv(ties.last().unwrap()) * flange;
        let _ = writeln!(
            out,
            "  <link name=\"tool0\"/>\n  <joint name=\"tool0_joint\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"tool0\"/>{}</joint>",
            origin(&tool)
        );
        out.push_str("</robot>\n");
        (out, ties)
    }

    /// The template's frames at `q` and its `tool0` (mm), read back from `text`.
    fn read_back(text: &str, n: usize, q: &[f64]) -> (Vec<Matrix4<f64>>, Matrix4<f64>) {
        let doc = roxmltree::Document::parse(text).unwrap();
        let joints: Vec<Joint> = doc
            .root_element()
            .children()
            .filter(|c| c.has_tag_name("joint"))
            .map(|j| joint_of(j).unwrap())
            .collect();
        let tool = joints.iter().find(|j| j.child == "tool0").unwrap().origin;
        let arm = arm_of(joints, n).unwrap();
        let frames = template_frames(&arm, q);
        let last = *frames.last().unwrap();
        (frames, last * tool)
    }

    #[test]
    fn a_support_package_template_takes_the_calibrated_chain_and_keeps_its_meshes() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let mut calibrated = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
        calibrated.joints[5].d_mm += 3.0;
        calibrated.joints[5].a_mm += 0.7;
        let (template, ties) = support_package(&nominal, None);
        let out = calibrated_template(&template, &nominal, &calibrated).unwrap();
        let (b_cal, flange_cal) = chain_origins(&links_of(&calibrated));
        for q in [
            [0.0; 6],
            [0.3, -0.4, 0.5, 1.1, -0.7, 2.0],
            [-1.2, 0.9, -0.2, -2.5, 1.3, -0.4],
        ] {
            let (theirs, tool0) = read_back(&out, 6, &q);
            let ours = dh_frames(&b_cal, &q);
            for k in 0..6 {
                let (mm, rad) = apart(&(ours[k] * ties[k]), &theirs[k]);
                assert!(mm < 1e-9 && rad < 1e-7, "link {}: {mm} mm {rad} rad", k + 1);
            }
            let (mm, rad) = apart(&(ours[5] * flange_cal), &tool0);
            assert!(mm < 1e-9 && rad < 1e-7, "tool0: {mm} mm {rad} rad");
        }
        for kept in [
            "package://support/meshes/link_3.stl",
            "<!-- from a support package -->",
            "xyz=\"1 2 3\" rpy=\"0 0 0.5\"",
            "effort=\"10\"",
        ] {
            assert!(out.contains(kept), "{kept} kept");
        }
        assert!(out.contains(&format!("written by cablecal for {}", calibrated.name)));
    }

    #[test]
    fn a_template_of_another_robot_or_convention_is_refused_naming_the_joint() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let (flipped, _) = support_package(&nominal, Some(2));
        let e = calibrated_template(&flipped, &nominal, &nominal).unwrap_err();
        assert!(
            e.0.contains("joint joint_3 of the template does not move as joint 3"),
            "{e}"
        );
        let (template, _) = support_package(&nominal, None);
        let five = template.replace(
            "type=\"revolute\"><parent link=\"link_5\"",
            "type=\"fixed\"><parent link=\"link_5\"",
        );
        let e = calibrated_template(&five, &nominal, &nominal).unwrap_err();
        assert!(
            e.0.contains("5 revolute joints in a chain, the robot file 6"),
            "{e}"
        );
        for (bad, says) in [("<robot", "not XML"), ("xyz=\"1 2 3\"", "")] {
            let text = if says.is_empty() {
                template.replace(bad, "xyz=\"1 2 x\"")
            } else {
                bad.to_string()
            };
            let e = calibrated_template(&text, &nominal, &nominal).unwrap_err();
            assert!(
                e.0.contains(if says.is_empty() {
                    "is not three numbers"
                } else {
                    says
                }),
                "{e}"
            );
        }
    }
}

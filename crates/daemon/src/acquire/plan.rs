//! The pose plan: generated (seeded, within the joint limits, the sensor's cable range and
//! the workspace box; chosen for the least predicted position error over the workspace, or
//! spread over the joint space) or read from a CSV file, and ordered into short tours.

use super::settings::PlanTable;
use crate::cell::motion::JointLimits;
use cablecal_core::design::{DesignSpec, i_optimal};
use cablecal_export::joints_csv::{JointCsvError, JointRow, joint_rows};
use cablecal_model::kinematics::flange_pose;
use cablecal_model::kinematics::links_of;
use cablecal_model::rng::Rng;
use cablecal_model::robot::RobotFile;
use nalgebra::Vector3;

/// Candidates drawn per planned pose; the spread selection keeps the farthest apart.
const OVERSAMPLE: usize = 4;

/// Joint ranges poses are drawn from, degrees.
fn ranges(robot: &RobotFile, t: &PlanTable) -> Vec<(f64, f64)> {
    robot
        .joints
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let (mut lo, mut hi) = (j.min_deg, j.max_deg);
            if k == 3 || k == 5 {
                lo = lo.max(-t.wrist_limit_deg);
                hi = hi.min(t.wrist_limit_deg);
            }
            let mid = 0.5 * (lo + hi);
            let half = 0.5 * (hi - lo) * t.range_fraction;
            (mid - half, mid + half)
        })
        .collect()
}

/// Whether the nominal model puts the cable point of pose `q` (degrees) inside the box
/// and the cable range.
fn fits(
    links: &[cablecal_model::kinematics::Link],
    q: &[f64],
    t: &PlanTable,
    tool: &Vector3<f64>,
    anchor: &Vector3<f64>,
) -> bool {
    let rad: Vec<f64> = q.iter().map(|v| v.to_radians()).collect();
    let p = flange_pose(links, &rad).transform(tool);
    let inside = (0..3).all(|k| p[k] >= t.workspace_min_mm[k] && p[k] <= t.workspace_max_mm[k]);
    let d = (p - anchor).norm();
    inside && d >= t.cable_range_mm[0] && d <= t.cable_range_mm[1]
}

/// What keeps pose `q` (degrees) out of the plan, if anything: a joint outside its limits
/// or beyond the wrist limit, the cable point outside the workspace box, or the cable
/// length outside the sensor's range (nominal model).
pub fn violation(
    robot: &RobotFile,
    q: &[f64],
    t: &PlanTable,
    tool: [f64; 3],
    anchor: [f64; 3],
) -> Option<String> {
    if q.len() != robot.joints.len() {
        return Some(format!(
            "{} joints, the robot has {}",
            q.len(),
            robot.joints.len()
        ));
    }
    for (k, (v, j)) in q.iter().zip(&robot.joints).enumerate() {
        if !(v.is_finite() && *v >= j.min_deg && *v <= j.max_deg) {
            return Some(format!(
                "joint {} = {v} deg is outside its limits [{}, {}]",
                k + 1,
                j.min_deg,
                j.max_deg
            ));
        }
        if (k == 3 || k == 5) && v.abs() > t.wrist_limit_deg {
            return Some(format!(
                "joint {} = {v} deg is beyond [plan] wrist_limit_deg = {}",
                k + 1,
                t.wrist_limit_deg
            ));
        }
    }
    let links = links_of(robot);
    let rad: Vec<f64> = q.iter().map(|v| v.to_radians()).collect();
    let p = flange_pose(&links, &rad).transform(&Vector3::from(tool));
    if let Some(k) = (0..3).find(|&k| p[k] < t.workspace_min_mm[k] || p[k] > t.workspace_max_mm[k])
    {
        return Some(format!(
            "the cable point is at {:.1} mm on axis {}, outside [plan] workspace_min_mm / workspace_max_mm [{}, {}]",
            p[k],
            ["x", "y", "z"][k],
            t.workspace_min_mm[k],
            t.workspace_max_mm[k]
        ));
    }
    let d = (p - Vector3::from(anchor)).norm();
    let [lo, hi] = t.cable_range_mm;
    (d < lo || d > hi).then(|| {
        format!("the cable would be {d:.1} mm long, outside [plan] cable_range_mm [{lo}, {hi}]")
    })
}

/// Checks every pose of a plan, whatever its source, before the first move; the error
/// names the first pose that cannot be measured (`origin` says where the plan came from).
pub fn check_all(
    robot: &RobotFile,
    poses: &[Vec<f64>],
    t: &PlanTable,
    tool: [f64; 3],
    anchor: [f64; 3],
    origin: &str,
) -> Result<(), PlanError> {
    for (k, q) in poses.iter().enumerate() {
        if let Some(why) = violation(robot, q, t, tool, anchor) {
            return Err(format!("{origin}: pose {}: {why}", k + 1).into());
        }
    }
    Ok(())
}

/// A pose plan that cannot be made or read: the message names the file and line, or the
/// `[plan]` key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct PlanError(pub String);

impl From<String> for PlanError {
    fn from(message: String) -> Self {
        PlanError(message)
    }
}

/// A generated plan: its poses in run order and, for an `i-optimal` design, the position
/// sigma each prefix predicts.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Joint angles, degrees, in run order.
    pub poses: Vec<Vec<f64>>,
    /// After the first k + 1 poses: the predicted RMS over random poses within the joint
    /// limits of the cable point's 3-D standard deviation, mm (`[plan] noise_mm` per
    /// point); empty for a `spread` plan.
    pub sigma_mm: Vec<f64>,
}

/// Random poses within the sampled ranges that fit the box and the cable range.
fn feasible(
    robot: &RobotFile,
    t: &PlanTable,
    tool: &Vector3<f64>,
    anchor: &Vector3<f64>,
    want: usize,
) -> Vec<Vec<f64>> {
    let links = links_of(robot);
    let r = ranges(robot, t);
    let mut rng = Rng::new(t.seed);
    let mut candidates = Vec::with_capacity(want);
    let mut tries = 0usize;
    while candidates.len() < want && tries < want * 50 {
        tries += 1;
        let q: Vec<f64> = r.iter().map(|&(lo, hi)| rng.range(lo, hi)).collect();
        if fits(&links, &q, t, tool, anchor) {
            candidates.push(q);
        }
    }
    candidates
}

/// `n` poses (degrees) as `[plan] design` says, ordered for little robot time with the
/// plan's joint limits: an `i-optimal` plan in blocks that each keep the design's order
/// (every block boundary a good design), a `spread` plan as one tour.
pub fn generate(
    robot: &RobotFile,
    t: &PlanTable,
    tool: [f64; 3],
    anchor: [f64; 3],
    n: usize,
) -> Result<Plan, PlanError> {
    let (tool_v, anchor_v) = (Vector3::from(tool), Vector3::from(anchor));
    let want = match t.design.as_str() {
        "spread" => n * OVERSAMPLE,
        _ => t.candidates.max(10 * n),
    };
    let candidates = feasible(robot, t, &tool_v, &anchor_v, want);
    if candidates.len() < n {
        return Err(format!(
            "[plan]: only {} random poses put the cable point inside workspace_min_mm..workspace_max_mm and cable_range_mm; widen them",
            candidates.len()
        ).into());
    }
    let limits = joint_limits(robot, t);
    let home = vec![0.0; robot.joints.len()];
    if t.design == "spread" {
        let r = ranges(robot, t);
        let scale: Vec<f64> = r.iter().map(|(lo, hi)| 1.0 / (hi - lo).max(1e-9)).collect();
        let chosen = farthest_points(&candidates, &scale, n);
        let order = super::tour::order(&home, &chosen, &limits);
        return Ok(Plan {
            poses: order.into_iter().map(|k| chosen[k].clone()).collect(),
            sigma_mm: Vec::new(),
        });
    }
    let mut cable = robot.clone();
    cable.cable.tool_mm = tool;
    let spec = DesignSpec {
        robot: &cable,
        anchor_mm: anchor,
        noise_mm: t.noise_mm,
        compliance: t.compliance,
        seed: t.seed,
    };
    let rad: Vec<Vec<f64>> = candidates
        .iter()
        .map(|q| q.iter().map(|v| v.to_radians()).collect())
        .collect();
    let design = i_optimal(&spec, &rad, n).map_err(|e| PlanError(format!("[plan] design: {e}")))?;
    let chosen: Vec<Vec<f64>> = design
        .order
        .iter()
        .map(|&k| candidates[k].clone())
        .collect();
    Ok(Plan {
        poses: in_blocks(&home, chosen, &limits),
        sigma_mm: design.sigma_mm,
    })
}

/// The first block of an `i-optimal` plan (enough to identify a six-axis arm's model);
/// every later block adds a quarter of the poses before it.
const FIRST_BLOCK: usize = 40;

/// `poses` (in design order) as blocks of growing size, each ordered as a short tour from
/// where the last one ended: any prefix that ends a block is a prefix of the design.
fn in_blocks(home: &[f64], poses: Vec<Vec<f64>>, limits: &[JointLimits]) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(poses.len());
    let mut start = 0;
    while start < poses.len() {
        let size = FIRST_BLOCK.max(start / 4);
        let block = &poses[start..(start + size).min(poses.len())];
        let from = out.last().map_or(home.to_vec(), Clone::clone);
        out.extend(
            super::tour::order(&from, block, limits)
                .into_iter()
                .map(|k| block[k].clone()),
        );
        start += block.len();
    }
    out
}

/// The moves' per-joint limits: `[plan] joint_speed_deg_s` (else the robot file's
/// `max_speed_deg_s`, else 100 deg/s) and `joint_accel_deg_s2`.
pub fn joint_limits(robot: &RobotFile, t: &PlanTable) -> Vec<JointLimits> {
    let pick = |v: &[f64], k: usize| v.get(k).or(v.last()).copied();
    (0..robot.joints.len())
        .map(|k| JointLimits {
            speed: pick(&t.joint_speed_deg_s, k)
                .or(robot.joints[k].max_speed_deg_s)
                .unwrap_or(100.0),
            accel: pick(&t.joint_accel_deg_s2, k).unwrap_or(500.0),
        })
        .collect()
}

/// Greedy farthest-point selection in range-normalised joint space.
fn farthest_points(c: &[Vec<f64>], scale: &[f64], n: usize) -> Vec<Vec<f64>> {
    let dist = |a: &[f64], b: &[f64]| -> f64 {
        a.iter()
            .zip(b)
            .zip(scale)
            .map(|((x, y), s)| ((x - y) * s).powi(2))
            .sum()
    };
    let mut nearest = vec![f64::INFINITY; c.len()];
    let mut picked = Vec::with_capacity(n);
    let mut next = 0;
    for _ in 0..n {
        picked.push(c[next].clone());
        nearest[next] = -1.0;
        let mut best = (0, f64::MIN);
        for (i, q) in c.iter().enumerate() {
            if nearest[i] < 0.0 {
                continue;
            }
            nearest[i] = nearest[i].min(dist(q, &c[next]));
            if nearest[i] > best.1 {
                best = (i, nearest[i]);
            }
        }
        next = best.0;
    }
    picked
}

/// Poses from CSV text: one pose per line, the robot's joint angles in degrees; a header
/// line and lines starting with `#` are skipped. Read with the `csv` crate: quoted fields,
/// `,` or `;` (found from the first line; with `;`, decimal commas). Errors name the line.
pub fn read_csv(text: &str, origin: &str, robot: &RobotFile) -> Result<Vec<Vec<f64>>, PlanError> {
    let joints = robot.joints.len();
    let rows = joint_rows(text, false).map_err(|e| match e {
        JointCsvError::NotCsv { line, message } => {
            PlanError(format!("{origin}:{line}: not CSV: {message}"))
        }
        JointCsvError::NotNumbers { line, text } => {
            PlanError(format!("{origin}:{line}: not {joints} numbers: {text:?}"))
        }
    })?;
    let mut poses = Vec::new();
    for JointRow {
        line, values: q, ..
    } in rows
    {
        if q.len() != joints {
            return Err(format!(
                "{origin}:{line}: {} values, the robot has {joints} joints",
                q.len()
            )
            .into());
        }
        for (k, (v, j)) in q.iter().zip(&robot.joints).enumerate() {
            if !(v.is_finite() && *v >= j.min_deg && *v <= j.max_deg) {
                return Err(format!(
                    "{origin}:{line}: joint {} = {v} deg is outside its limits [{}, {}]",
                    k + 1,
                    j.min_deg,
                    j.max_deg
                )
                .into());
            }
        }
        poses.push(q);
    }
    if poses.is_empty() {
        return Err(format!("{origin}: no poses").into());
    }
    Ok(poses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::robot::IRB120_NOMINAL;

    fn robot() -> RobotFile {
        RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap()
    }

    #[test]
    fn pose_files_with_semicolons_quotes_and_comments_read_alike() {
        let r = robot();
        let a = read_csv("q1,q2,q3,q4,q5,q6\n0,10.5,0,0,30,0\n", "a.csv", &r).unwrap();
        let b = read_csv("# poses\nq1;q2;q3;q4;q5;q6\n0;10,5;0;0;30;0\n", "b.csv", &r).unwrap();
        let c = read_csv("\"0\",\"10.5\",0,0,30,0\n", "c.csv", &r).unwrap();
        assert_eq!(a, b);
        assert_eq!(a, c);
        let e = read_csv("0,0,0,0,30,0\n0;0\n", "d.csv", &r)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("d.csv:2:"), "{e}");
    }

    #[test]
    fn every_pose_of_any_plan_is_checked_and_the_first_bad_one_named() {
        let t = PlanTable::default();
        let (tool, anchor) = ([0.0, 0.0, 30.0], [400.0, -400.0, 0.0]);
        let good = vec![0.0, 0.0, 0.0, 0.0, 30.0, 0.0];
        assert_eq!(violation(&robot(), &good, &t, tool, anchor), None);
        // Reaching down and forward: some pose puts the cable point below the floor.
        let low = (0..=11)
            .flat_map(|a| {
                (0..=18).map(move |b| {
                    vec![0.0, 10.0 * a as f64, 70.0 - 10.0 * b as f64, 0.0, 90.0, 0.0]
                })
            })
            .find(|q| {
                violation(&robot(), q, &t, tool, anchor).is_some_and(|w| w.contains("axis z"))
            })
            .expect("a pose below the floor");
        let why = violation(&robot(), &low, &t, tool, anchor).unwrap();
        assert!(why.contains("workspace_min_mm"), "{why}");
        let tight = PlanTable {
            wrist_limit_deg: 90.0,
            ..t.clone()
        };
        let wrist = vec![0.0, 0.0, 0.0, 120.0, 30.0, 0.0];
        let why = violation(&robot(), &wrist, &tight, tool, anchor).unwrap();
        assert!(why.contains("wrist_limit_deg"), "{why}");
        let far = PlanTable {
            cable_range_mm: [50.0, 100.0],
            ..t.clone()
        };
        let why = violation(&robot(), &good, &far, tool, anchor).unwrap();
        assert!(why.contains("cable_range_mm"), "{why}");
        let e = check_all(&robot(), &[good.clone(), low], &t, tool, anchor, "p.csv").unwrap_err();
        assert!(e.to_string().starts_with("p.csv: pose 2:"), "{e}");
        // A generated plan passes its own check.
        let plan = generate(&robot(), &t, tool, anchor, 50).unwrap().poses;
        check_all(&robot(), &plan, &t, tool, anchor, "generated").unwrap();
    }

    #[test]
    fn generated_poses_fit_limits_box_and_range_and_are_spread() {
        let t = PlanTable::default();
        let (tool, anchor) = ([0.0, 0.0, 30.0], [400.0, -400.0, 0.0]);
        let p = generate(&robot(), &t, tool, anchor, 300).unwrap().poses;
        assert_eq!(p.len(), 300);
        let links = links_of(&robot());
        for q in &p {
            assert!(fits(
                &links,
                q,
                &t,
                &Vector3::from(tool),
                &Vector3::from(anchor)
            ));
            for (v, j) in q.iter().zip(&robot().joints) {
                assert!(*v >= j.min_deg && *v <= j.max_deg);
            }
        }
        // Spread: every joint's poses cover most of its sampled range.
        for (k, (lo, hi)) in ranges(&robot(), &t).iter().enumerate() {
            let (a, b) = p
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q[k]), b.max(q[k])));
            assert!(
                (b - a) > 0.7 * (hi - lo),
                "joint {k}: {a}..{b} of {lo}..{hi}"
            );
        }
        // Deterministic for a seed, different for another.
        assert_eq!(p, generate(&robot(), &t, tool, anchor, 300).unwrap().poses);
        let other = PlanTable {
            seed: 2,
            ..t.clone()
        };
        assert_ne!(
            p,
            generate(&robot(), &other, tool, anchor, 300).unwrap().poses
        );
    }

    #[test]
    fn an_impossible_box_is_refused_by_name() {
        let t = PlanTable {
            workspace_min_mm: [5000.0, 5000.0, 5000.0],
            workspace_max_mm: [5001.0, 5001.0, 5001.0],
            ..Default::default()
        };
        let e = generate(&robot(), &t, [0.0; 3], [0.0; 3], 10)
            .unwrap_err()
            .to_string();
        assert!(e.contains("workspace_min_mm"), "{e}");
    }

    #[test]
    fn csv_poses_are_checked_against_the_limits() {
        let r = robot();
        let ok = read_csv(
            "q1,q2,q3,q4,q5,q6\n0,0,0,0,30,0\n# c\n10,5,5,0,20,0\n",
            "p.csv",
            &r,
        );
        assert_eq!(ok.unwrap().len(), 2);
        let e = read_csv("0,0,0,0,30,0\n0,200,0,0,0,0\n", "p.csv", &r)
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.csv:2") && e.contains("joint 2"), "{e}");
        let e = read_csv("0,0,0\n", "p.csv", &r).unwrap_err().to_string();
        assert!(e.contains("p.csv:1"), "{e}");
    }
}

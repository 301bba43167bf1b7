//! ROS 2 bags as input: a joint stream (`sensor_msgs/msg/JointState`) and a cable length
//! (`std_msgs/msg/Float64`, metres), with no plan and no "move done" events. Points are
//! found the way the daemon finds them, by the same window logic: whenever the robot has
//! moved (a joint by more than [`MOVED_DEG`] since the last point) a window is armed, and
//! it measures once the joints have stood still for the settle time. The settings are the
//! bag's own (a bag of `acquire export-ros2` carries its run's) or the daemon's defaults.

use super::mcap_log::point_of;
use super::{InputError, Loaded};
use cablecal_log::measure::{EgmSample, LengthSample, Measured, Measurer, Outcome, WindowOptions};
use cablecal_log::ros2::{BagStreams, read_bag};
use cablecal_model::cluster::wrist_groups;
use cablecal_model::point::Dataset;

/// A joint that moves more than this (degrees) from where the last point was measured
/// means a new pose.
pub const MOVED_DEG: f64 = 0.1;

/// The topics a bag is read from, and the names of the robot's joints on its joint topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagTopics {
    pub joint: String,
    pub length: String,
    /// The robot file's joint names, in kinematic order; empty: `joint_1` ... for as many
    /// joints as the robot has (the robot file's own default names).
    pub joint_names: Vec<String>,
}

impl Default for BagTopics {
    fn default() -> Self {
        BagTopics {
            joint: cablecal_log::ros2::JOINT_TOPIC.into(),
            length: cablecal_log::ros2::LENGTH_TOPIC.into(),
            joint_names: Vec::new(),
        }
    }
}

impl BagTopics {
    /// The joint names to read, for a robot of `joints` joints.
    fn names_for(&self, joints: usize) -> Vec<String> {
        match self.joint_names.is_empty() {
            true => (1..=joints).map(|k| format!("joint_{k}")).collect(),
            false => self.joint_names.clone(),
        }
    }
}

/// The samples of both streams merged in time order (joints in degrees, lengths in mm).
enum Sample<'a> {
    Joints(u64, &'a [f64]),
    Length(u64, f64),
}

fn merged(s: &BagStreams) -> Vec<Sample<'_>> {
    let mut out: Vec<Sample<'_>> = s
        .joints
        .iter()
        .map(|(t, q)| Sample::Joints(*t, q))
        .collect();
    out.extend(
        s.lengths
            .iter()
            .map(|(t, v)| Sample::Length(*t, v * 1000.0)),
    );
    out.sort_by_key(|x| match x {
        Sample::Joints(t, _) | Sample::Length(t, _) => *t,
    });
    out
}

/// The points of a bag's streams, by the window logic with `opts`.
pub fn points(s: &BagStreams, opts: WindowOptions) -> Vec<Measured> {
    let mut m = Measurer::new(opts);
    let (mut out, mut last): (Vec<Measured>, Option<Vec<f64>>) = (Vec::new(), None);
    let mut armed = false;
    for (seq, sample) in merged(s).into_iter().enumerate() {
        let now = match sample {
            Sample::Joints(t, q) => {
                let deg: Vec<f64> = q.iter().map(|v| v.to_degrees()).collect();
                let moved = last
                    .as_ref()
                    .is_none_or(|l| l.iter().zip(&deg).any(|(a, b)| (a - b).abs() > MOVED_DEG));
                if moved && !armed {
                    m.begin(t);
                    armed = true;
                }
                m.push_egm(EgmSample {
                    mono_ns: t,
                    seq: seq as u32,
                    gap_before: false,
                    joints_deg: deg,
                    robot_time_s: None,
                });
                t
            }
            Sample::Length(t, v) => {
                m.push_length(LengthSample {
                    mono_ns: t,
                    value: v,
                });
                t
            }
        };
        match m.poll(now) {
            Some(Outcome::Point(p)) => {
                last = Some(p.joints_deg.clone());
                out.push(p);
                armed = false;
            }
            Some(Outcome::Disturbed(_)) => m.begin(now),
            None => {}
        }
    }
    out
}

/// The pose group of every found point. A bag that carries its run (`acquire
/// export-ros2`) gives every point its plan pose's group, labelled as the log labels it,
/// so that the bag's calibration folds like the log's; a point at no plan pose (within
/// [`AT_POSE_DEG`]) is a group of its own kind. Other bags are grouped by wrist
/// orientation, as the daemon groups its plans.
fn group_labels(
    path: &str,
    found: &[Measured],
    streams: &BagStreams,
    limits_deg: &[(f64, f64)],
) -> Vec<String> {
    if let Some(run) = streams.run.as_ref().filter(|r| !r.pose_groups.is_empty()) {
        let plan = super::mcap_log::plan_id(&run.poses_deg);
        return found
            .iter()
            .map(|p| match nearest_pose(&p.joints_deg, &run.poses_deg) {
                Some(k) if k < run.pose_groups.len() => {
                    format!("plan{plan:016x}:g{}", run.pose_groups[k])
                }
                _ => format!("{path}:off-plan"),
            })
            .collect();
    }
    let poses: Vec<Vec<f64>> = found.iter().map(|p| p.joints_deg.clone()).collect();
    let spans: Vec<f64> = limits_deg.iter().map(|(lo, hi)| hi - lo).collect();
    if poses.is_empty() {
        return Vec::new();
    }
    wrist_groups(&poses, &spans, 1)
        .into_iter()
        .map(|g| format!("{path}:g{g}"))
        .collect()
}

/// A measured point is at a plan pose when no joint is further from it than this
/// (degrees): the robot settles on its command to within far less, and a plan's poses lie
/// far further apart.
pub const AT_POSE_DEG: f64 = 0.5;

/// The plan pose `q` stands at, if any (the nearest, by the largest joint difference).
fn nearest_pose(q: &[f64], poses: &[Vec<f64>]) -> Option<usize> {
    let distance = |p: &Vec<f64>| {
        p.iter()
            .zip(q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    poses
        .iter()
        .enumerate()
        .map(|(k, p)| (k, distance(p)))
        .filter(|&(_, d)| d <= AT_POSE_DEG)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// A bag read as one session (the run's, when the bag carries it; else labelled by the
/// file), with its run's guess of the cable point (see [`group_labels`] for the groups).
pub fn load(
    path: &str,
    bytes: &[u8],
    topics: &BagTopics,
    limits_deg: &[(f64, f64)],
) -> Result<Loaded, InputError> {
    let names = topics.names_for(limits_deg.len());
    let streams = read_bag(bytes, &topics.joint, &topics.length, &names)
        .map_err(|e| InputError::file(path, e.to_string()))?;
    let joints = names.len();
    let opts = WindowOptions {
        joints,
        target_tolerance_deg: 0.0,
        ..streams.window.unwrap_or_default()
    };
    let found = points(&streams, opts);
    let mut notes = vec![format!(
        "{path}: a ROS 2 bag: {} joint states, {} cable lengths, {} points found by the window logic{}",
        streams.joints.len(),
        streams.lengths.len(),
        found.len(),
        if streams.window.is_some() {
            " with the run's settings"
        } else {
            " with the default settings"
        }
    )];
    if streams.skipped > 0 {
        notes.push(format!(
            "{path}: {} messages did not decode (or held fewer positions than names) and were skipped",
            streams.skipped
        ));
    }
    let mut data = Dataset::default();
    let session = data.session_index(streams.run.as_ref().map_or(path, |r| &r.session));
    for (p, group) in found
        .iter()
        .zip(group_labels(path, &found, &streams, limits_deg))
    {
        let group = data.group_index(&group);
        data.points.push(point_of(p, session, group));
    }
    Ok(Loaded {
        data,
        notes,
        tool_mm: streams.run.as_ref().and_then(|r| r.tool_mm),
        recorded_robots: Vec::new(),
        sim_truth: None,
    })
}

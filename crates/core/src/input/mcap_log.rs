//! The daemon's MCAP logs as calibration input: their stored points, or points re-derived
//! from the raw streams (the log format itself is `cablecal-log`).

use super::{Dataset, InputError, Loaded, Point, Reading};
use cablecal_log::measure::Measured;
use cablecal_log::reader::{read_log, rederive, sim_truth};

/// An identifier of a plan: a hash (FNV-1a) of its poses' bits.
pub(super) fn plan_id(poses: &[Vec<f64>]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for v in poses.iter().flatten() {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The points of a log file as a dataset; notes (a cut-off file) and the log's guess of the
/// cable attachment point are returned beside it.
pub fn load(path: &str, rederived: bool) -> Result<Loaded, InputError> {
    let bytes =
        std::fs::read(path).map_err(|e| InputError::file(path, format!("cannot read: {e}")))?;
    let log = read_log(&bytes, rederived).map_err(|e| InputError::file(path, e.to_string()))?;
    let truth = sim_truth(&bytes);
    let mut notes = Vec::new();
    if let Some(why) = &log.cut_off {
        notes.push(format!(
            "{path}: the file ends early ({why}); using its {} complete points",
            log.points.len()
        ));
    }
    let session = log
        .run
        .as_ref()
        .map(|r| r.session.clone())
        .unwrap_or_default();
    let tool = log.run.as_ref().and_then(|r| r.tool_mm);
    let groups = log
        .run
        .as_ref()
        .map(|r| r.pose_groups.clone())
        .unwrap_or_default();
    let plan = log.run.as_ref().map_or(0, |r| plan_id(&r.poses_deg));
    let recorded_robots = log
        .run
        .as_ref()
        .filter(|r| !r.robot_toml.trim().is_empty())
        .map(|r| vec![(path.to_string(), r.robot_toml.clone())])
        .unwrap_or_default();
    let measured: Vec<(String, Option<usize>, Measured)> = if rederived {
        rederive(&log)
            .into_iter()
            .map(|(pose, m)| (session.clone(), groups.get(pose).copied(), m))
            .collect()
    } else {
        log.points
            .into_iter()
            .map(|p| (p.session, p.group, p.measured))
            .collect()
    };
    let mut data = Dataset::default();
    for (label, group, m) in measured {
        let session = data.session_index(&label);
        // A plan's groups are the same wherever its points were recorded (a resumed run,
        // a new session after a tare): labelled by the plan, not by the file.
        let group = match group {
            Some(g) => data.group_index(&format!("plan{plan:016x}:g{g}")),
            None => data.group_index(&format!("{path}:all")),
        };
        data.points.push(point_of(&m, session, group));
    }
    Ok(Loaded {
        data,
        notes,
        tool_mm: tool,
        recorded_robots,
        sim_truth: truth,
    })
}

/// The calibration point of a measured window (joints to radians) in `session` and `group`.
pub fn point_of(m: &Measured, session: usize, group: usize) -> Point {
    Point {
        q: m.joints_deg.iter().map(|v| v.to_radians()).collect(),
        reading: Reading::Length(m.length),
        session,
        xyz: None,
        group,
    }
}

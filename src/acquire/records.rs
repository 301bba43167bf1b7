//! What the MCAP log holds: its topics, the JSON message of each, and the JSON Schema that
//! lets Foxglove and other tools open it. The writer (the daemon) and the reader
//! (`calibrate`) share these types, so the two cannot drift apart.

use super::window::Measured;
use serde::{Deserialize, Serialize};

/// The log's channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    Run,
    Egm,
    Length,
    Fault,
    Step,
    Point,
    Disturbance,
    Diagnostics,
    Clock,
    Progress,
}

impl Topic {
    pub const ALL: [Topic; 10] = [
        Topic::Run,
        Topic::Egm,
        Topic::Length,
        Topic::Fault,
        Topic::Step,
        Topic::Point,
        Topic::Disturbance,
        Topic::Diagnostics,
        Topic::Clock,
        Topic::Progress,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Topic::Run => "/run",
            Topic::Egm => "/robot/egm",
            Topic::Length => "/indicator/length",
            Topic::Fault => "/indicator/fault",
            Topic::Step => "/robot/step",
            Topic::Point => "/sync/point",
            Topic::Disturbance => "/sync/disturbance",
            Topic::Diagnostics => "/diagnostics",
            Topic::Clock => "/robot/clock",
            Topic::Progress => "/progress",
        }
    }

    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Schema name and JSON Schema text.
    pub fn schema(self) -> (&'static str, String) {
        let (name, props): (&str, &[(&str, &str)]) = match self {
            Topic::Run => (
                "cablecal.Run",
                &[
                    ("session", "string"),
                    ("software_version", "string"),
                    ("file_index", "integer"),
                    ("first_pose", "integer"),
                    ("poses_deg", "array"),
                    ("window", "object"),
                    ("resumed_from", "string_or_null"),
                    ("robot_toml", "string"),
                ],
            ),
            Topic::Egm => (
                "cablecal.EgmFeedback",
                &[
                    ("seq", "integer"),
                    ("tm_ms", "integer"),
                    ("t_mono_ns", "integer"),
                    ("robot_time_s", "number_or_null"),
                    ("joints_deg", "array"),
                    ("planned_deg", "array"),
                    ("motor", "string"),
                    ("rapid", "string"),
                    ("mci", "string"),
                    ("gap_before", "boolean"),
                ],
            ),
            Topic::Length => (
                "cablecal.IndicatorReading",
                &[
                    ("seq", "integer"),
                    ("value", "number"),
                    ("unit", "string"),
                    ("registers", "array"),
                    ("sent_mono_ns", "integer"),
                    ("received_mono_ns", "integer"),
                    ("sample_mono_ns", "integer"),
                ],
            ),
            Topic::Fault => (
                "cablecal.IndicatorFault",
                &[
                    ("kind", "string"),
                    ("message", "string"),
                    ("from_mono_ns", "integer"),
                    ("to_mono_ns", "integer"),
                ],
            ),
            Topic::Step => (
                "cablecal.PoseStep",
                &[
                    ("pose_index", "integer"),
                    ("command", "integer"),
                    ("event", "string"),
                    ("target_deg", "array"),
                    ("t_mono_ns", "integer"),
                    ("message", "string_or_null"),
                ],
            ),
            Topic::Point => (
                "cablecal.MeasurementPoint",
                &[
                    ("index", "integer"),
                    ("pose_index", "integer"),
                    ("session", "string"),
                    ("attempt", "integer"),
                    ("joints_deg", "array"),
                    ("joints_std_deg", "array"),
                    ("length", "number"),
                    ("length_std", "number"),
                    ("egm_samples", "integer"),
                    ("readings", "integer"),
                    ("start_mono_ns", "integer"),
                    ("end_mono_ns", "integer"),
                    ("first_seq", "integer"),
                    ("last_seq", "integer"),
                    ("robot_time_s", "array_or_null"),
                ],
            ),
            Topic::Disturbance => (
                "cablecal.Disturbance",
                &[
                    ("pose_index", "integer"),
                    ("attempt", "integer"),
                    ("reason", "object"),
                ],
            ),
            Topic::Diagnostics => (
                "cablecal.Diagnostics",
                &[
                    ("egm", "object"),
                    ("indicator", "object"),
                    ("rws", "object"),
                    ("points", "integer"),
                    ("remeasured", "integer"),
                    ("poses_failed", "integer"),
                ],
            ),
            Topic::Clock => (
                "cablecal.ClockEstimate",
                &[
                    ("offset_ms", "number"),
                    ("drift_ppm", "number"),
                    ("samples", "integer"),
                    ("buckets", "integer"),
                ],
            ),
            Topic::Progress => (
                "cablecal.Progress",
                &[
                    ("done", "integer"),
                    ("total", "integer"),
                    ("rate_per_s", "number"),
                    ("eta_s", "number_or_null"),
                ],
            ),
        };
        let properties: serde_json::Map<String, serde_json::Value> = props
            .iter()
            .map(|(k, t)| {
                let ty = match *t {
                    "string_or_null" => serde_json::json!(["string", "null"]),
                    "number_or_null" => serde_json::json!(["number", "null"]),
                    "array_or_null" => serde_json::json!(["array", "null"]),
                    t => serde_json::json!(t),
                };
                (k.to_string(), serde_json::json!({ "type": ty }))
            })
            .collect();
        let schema = serde_json::json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": name,
            "type": "object",
            "properties": properties,
        });
        (name, schema.to_string())
    }
}

/// `/run`: the first message of every file, so that a cut-off file still says what it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMsg {
    pub session: String,
    pub software_version: String,
    pub file_index: u32,
    /// Index in `poses_deg` of the first pose this file measures (after a resume).
    pub first_pose: usize,
    pub poses_deg: Vec<Vec<f64>>,
    pub window: super::window::WindowOptions,
    pub resumed_from: Option<String>,
    pub robot_toml: String,
    /// The configured guesses of the cable attachment point (flange frame) and anchor
    /// (base frame), mm: starting values for the calibration.
    #[serde(default)]
    pub tool_mm: Option<[f64; 3]>,
    #[serde(default)]
    pub anchor_mm: Option<[f64; 3]>,
}

/// `/robot/egm`: one feedback message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EgmMsg {
    pub seq: u32,
    pub tm_ms: u32,
    pub t_mono_ns: u64,
    pub robot_time_s: Option<f64>,
    pub joints_deg: Vec<f64>,
    pub planned_deg: Vec<f64>,
    pub motor: String,
    pub rapid: String,
    pub mci: String,
    pub gap_before: bool,
}

/// `/indicator/length`: one reading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LengthMsg {
    pub seq: u64,
    pub value: f64,
    pub unit: String,
    pub registers: Vec<u16>,
    pub sent_mono_ns: u64,
    pub received_mono_ns: u64,
    pub sample_mono_ns: u64,
}

/// `/indicator/fault`: one failed poll.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultMsg {
    pub kind: String,
    pub message: String,
    pub from_mono_ns: u64,
    pub to_mono_ns: u64,
}

/// `/robot/step`: a pose commanded, reached, or not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepMsg {
    pub pose_index: usize,
    pub command: u64,
    /// commanded | done | timeout | failed | given_up
    pub event: String,
    pub target_deg: Vec<f64>,
    pub t_mono_ns: u64,
    pub message: Option<String>,
}

/// `/sync/point`: a stored measurement point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointMsg {
    pub index: usize,
    pub pose_index: usize,
    pub session: String,
    /// Windows measured at this pose before this one was good.
    pub attempt: u32,
    #[serde(flatten)]
    pub measured: Measured,
}

/// `/sync/disturbance`: a window that was measured again.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DisturbanceMsg<'a> {
    pub pose_index: usize,
    pub attempt: u32,
    pub reason: &'a super::window::Disturbance,
}

/// `/progress`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProgressMsg {
    pub done: usize,
    pub total: usize,
    pub rate_per_s: f64,
    pub eta_s: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_an_object_schema_and_a_unique_name() {
        let mut names = std::collections::BTreeSet::new();
        for t in Topic::ALL {
            let (name, text) = t.schema();
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(v["type"], "object");
            assert!(names.insert(name));
            assert_eq!(Topic::from_name(t.name()), Some(t));
        }
    }
}

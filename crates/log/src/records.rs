//! What the MCAP log holds: its topics, the JSON message of each, and the JSON Schema that
//! lets Foxglove and other tools open it. The writer (the daemon) and the reader
//! (`calibrate`) share these types, so the two cannot drift apart.

use crate::measure::Measured;
use schemars::JsonSchema;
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
    /// Foxglove's channels (see [`crate::foxglove`]).
    JointStates,
    Tf,
    Scene,
    Log,
    RobotDescription,
}

impl Topic {
    pub const ALL: [Topic; 15] = [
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
        Topic::JointStates,
        Topic::Tf,
        Topic::Scene,
        Topic::Log,
        Topic::RobotDescription,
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
            Topic::JointStates => "/joint_states",
            Topic::Tf => "/tf",
            Topic::Scene => "/scene",
            Topic::Log => "/log",
            Topic::RobotDescription => "/robot_description",
        }
    }

    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Schema name of the topic's messages.
    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::Run => "cablecal.Run",
            Topic::Egm => "cablecal.EgmFeedback",
            Topic::Length => "cablecal.IndicatorReading",
            Topic::Fault => "cablecal.IndicatorFault",
            Topic::Step => "cablecal.PoseStep",
            Topic::Point => "cablecal.MeasurementPoint",
            Topic::Disturbance => "cablecal.Disturbance",
            Topic::Diagnostics => "cablecal.Diagnostics",
            Topic::Clock => "cablecal.ClockEstimate",
            Topic::Progress => "cablecal.Progress",
            Topic::JointStates => "foxglove.JointStates",
            Topic::Tf => "foxglove.FrameTransforms",
            Topic::Scene => "foxglove.SceneUpdate",
            Topic::Log => "foxglove.Log",
            Topic::RobotDescription => "foxglove.RobotDescription",
        }
    }

    /// Whether the topic carries one of Foxglove's own message types.
    pub fn is_foxglove(self) -> bool {
        self.schema_name().starts_with("foxglove.")
    }

    /// Schema name and JSON Schema text. The project's own topics: draft 2020-12, every
    /// subschema inline so that viewers without `$ref` support read it, derived from the
    /// message type itself so that the two cannot drift apart. Foxglove's: the schema as
    /// Foxglove publishes it.
    pub fn schema(self) -> (&'static str, String) {
        use crate::foxglove as fx;
        let published = |text: &str| (self.schema_name(), text.to_string());
        let schema = match self {
            Topic::Run => schema_of::<RunMsg>(),
            Topic::Egm => schema_of::<EgmMsg>(),
            Topic::Length => schema_of::<LengthMsg>(),
            Topic::Fault => schema_of::<FaultMsg>(),
            Topic::Step => schema_of::<StepMsg>(),
            Topic::Point => schema_of::<PointMsg>(),
            Topic::Disturbance => schema_of::<DisturbanceMsg<'static>>(),
            Topic::Diagnostics => schema_of::<DiagnosticsMsg>(),
            Topic::Clock => schema_of::<ClockMsg>(),
            Topic::Progress => schema_of::<ProgressMsg>(),
            Topic::JointStates => return published(fx::JOINT_STATES_SCHEMA),
            Topic::Tf => return published(fx::FRAME_TRANSFORMS_SCHEMA),
            Topic::Scene => return published(fx::SCENE_UPDATE_SCHEMA),
            Topic::Log => return published(fx::LOG_SCHEMA),
            Topic::RobotDescription => return published(fx::ROBOT_DESCRIPTION_SCHEMA),
        };
        let mut value = schema.to_value();
        if let Some(object) = value.as_object_mut() {
            object.insert("title".into(), self.schema_name().into());
        }
        (self.schema_name(), value.to_string())
    }
}

/// The JSON Schema of `T`, with subschemas inline.
fn schema_of<T: JsonSchema>() -> schemars::Schema {
    schemars::generate::SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>()
}

/// `/run`: the first message of every file, so that a cut-off file still says what it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RunMsg {
    pub session: String,
    pub software_version: String,
    pub file_index: u32,
    /// Index in `poses_deg` of the first pose this file measures (after a resume).
    pub first_pose: usize,
    pub poses_deg: Vec<Vec<f64>>,
    pub window: crate::measure::WindowOptions,
    pub resumed_from: Option<String>,
    pub robot_toml: String,
    /// The configured guesses of the cable attachment point (flange frame) and anchor
    /// (base frame), mm: starting values for the calibration.
    #[serde(default)]
    pub tool_mm: Option<[f64; 3]>,
    #[serde(default)]
    pub anchor_mm: Option<[f64; 3]>,
    /// Tares of the indicator counted in the log directory when the run started (a resume
    /// after another tare starts a new session); `None` in logs from before the count.
    #[serde(default)]
    pub tares: Option<u64>,
    /// The plan's pose group of each pose in `poses_deg` (clusters of nearby wrist
    /// orientations): grouped validation holds out whole groups. Empty in older logs.
    #[serde(default)]
    pub pose_groups: Vec<usize>,
}

/// `/robot/egm`: one feedback message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FaultMsg {
    pub kind: String,
    pub message: String,
    pub from_mono_ns: u64,
    pub to_mono_ns: u64,
}

/// `/robot/step`: a pose commanded, reached, or not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StepMsg {
    pub pose_index: usize,
    pub command: u64,
    pub event: StepEvent,
    pub target_deg: Vec<f64>,
    pub t_mono_ns: u64,
    pub message: Option<String>,
}

/// What happened to a commanded pose, serialised by name (`"done"`, `"given_up"`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StepEvent {
    /// The command was written to the controller.
    Commanded,
    /// The controller reported the move done.
    Done,
    /// The move did not finish within the move timeout.
    Timeout,
    /// Writing the command or reading the controller failed.
    Failed,
    /// The pose was abandoned after too many disturbed windows or failures.
    GivenUp,
}

/// `/sync/point`: a stored measurement point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PointMsg {
    pub index: usize,
    pub pose_index: usize,
    pub session: String,
    /// Windows measured at this pose before this one was good.
    pub attempt: u32,
    /// The plan's pose group of this pose (see `RunMsg::pose_groups`); absent in older logs.
    #[serde(default)]
    pub group: Option<usize>,
    #[serde(flatten)]
    pub measured: Measured,
}

/// `/sync/disturbance`: a window that was measured again.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct DisturbanceMsg<'a> {
    pub pose_index: usize,
    pub attempt: u32,
    pub reason: &'a crate::measure::Disturbance,
}

/// `/progress`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct ProgressMsg {
    pub done: usize,
    pub total: usize,
    pub rate_per_s: f64,
    pub eta_s: Option<f64>,
}

/// `/diagnostics`: fault and sequence counters since the start of the run, written at
/// every file split and at the end.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DiagnosticsMsg {
    pub egm: EgmCounts,
    pub indicator: IndicatorCounts,
    pub rws: RwsCounts,
    /// Points stored so far.
    pub points: usize,
    /// Windows measured again after a disturbance.
    pub remeasured: u64,
    /// Poses given up.
    pub poses_failed: usize,
}

/// EGM stream counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EgmCounts {
    /// Datagrams accepted.
    pub received: u64,
    /// Sequence numbers skipped.
    pub lost: u64,
    /// Runs of skipped sequence numbers.
    pub gaps: u64,
    /// Sequence restarts (a controller restart).
    pub resets: u64,
    /// Repeated or out-of-order sequence numbers (dropped).
    pub stale: u64,
    /// Datagrams from an address other than the controller's (dropped).
    pub wrong_source: u64,
    /// Datagrams that did not decode (dropped).
    pub malformed: u64,
    /// Datagrams larger than any EGM message (dropped).
    pub oversized: u64,
    /// Datagrams far ahead of the stream that the next one did not confirm (dropped).
    #[serde(default)]
    pub unconfirmed: u64,
}

/// Indicator (Modbus RTU) counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct IndicatorCounts {
    pub timeouts: u64,
    pub bad_crc: u64,
    /// Modbus exception replies.
    pub exceptions: u64,
    /// Readings whose status register flagged them invalid.
    pub invalid_status: u64,
    /// Times the serial port went away.
    pub port_lost: u64,
    /// Replies whose registers did not decode as the configured value.
    #[serde(default)]
    pub decode: u64,
    /// Successful reopenings of the port.
    pub reopens: u64,
    /// Polls whose reply came after bytes that belonged to no reply.
    pub garbage_events: u64,
    /// Bytes skipped because they belonged to no reply.
    pub garbage_bytes: u64,
    /// Resynchronisations (drains) after a fault.
    pub resyncs: u64,
}

/// RWS (HTTP) counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RwsCounts {
    pub requests: u64,
    /// Authentication handshakes (logins).
    pub handshakes: u64,
    /// Logins repeated after the controller dropped the session.
    pub reauthentications: u64,
    /// Waits after the controller answered busy (503).
    pub busy_backoffs: u64,
}

/// `/robot/clock`: the offset and drift between the controller's clock (EgmClock) and the
/// host's wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ClockMsg {
    /// Host minus controller time at the latest sample, ms (includes the transport delay).
    pub offset_ms: f64,
    /// Rate of change of the offset, parts per million.
    pub drift_ppm: f64,
    /// Time pairs seen.
    pub samples: u64,
    /// One-second buckets in the fit.
    pub buckets: usize,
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

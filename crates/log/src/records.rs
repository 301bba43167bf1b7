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
    /// Session id: one tare of the cable sensor, whose zero the calibration identifies once.
    pub session: String,
    /// Version of the cablecal software that wrote the file.
    pub software_version: String,
    /// Index of this file in its run (0 for the first; a split starts the next).
    pub file_index: u32,
    /// Index in `poses_deg` of the first pose this file measures (after a resume).
    pub first_pose: usize,
    /// The whole pose plan: joint angles of each pose, degrees, in run order.
    pub poses_deg: Vec<Vec<f64>>,
    /// The window logic that defined every point of the run.
    pub window: crate::measure::WindowOptions,
    /// The log this run resumed, if any.
    pub resumed_from: Option<String>,
    /// The nominal robot file (TOML) the run planned with.
    pub robot_toml: String,
    /// The configured guesses of the cable attachment point (flange frame) and anchor
    /// (base frame), mm: starting values for the calibration.
    #[serde(default)]
    pub tool_mm: Option<[f64; 3]>,
    /// The configured guess of the cable anchor in the base frame, mm.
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
    /// EGM sequence number of the feedback message.
    pub seq: u32,
    /// Controller's EGM time stamp, milliseconds (wraps).
    pub tm_ms: u32,
    /// Receive time on the host monotonic clock, nanoseconds.
    pub t_mono_ns: u64,
    /// Controller's clock, seconds, when the message carries it.
    pub robot_time_s: Option<f64>,
    /// Measured joint angles, degrees.
    pub joints_deg: Vec<f64>,
    /// Planned (commanded) joint angles, degrees; empty when not sent.
    pub planned_deg: Vec<f64>,
    /// Motor state as the controller reports it.
    pub motor: String,
    /// RAPID execution state.
    pub rapid: String,
    /// EGM (motion correction interface) state.
    pub mci: String,
    /// Sequence numbers were lost (or the sequence restarted) just before this message.
    pub gap_before: bool,
}

/// `/indicator/length`: one reading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LengthMsg {
    /// Poll number of the reading.
    pub seq: u64,
    /// Cable length in `unit`.
    pub value: f64,
    /// Unit of `value` (the indicator configuration's, normally mm).
    pub unit: String,
    /// The raw holding registers the value was decoded from.
    pub registers: Vec<u16>,
    /// When the request was sent, host monotonic clock, nanoseconds.
    pub sent_mono_ns: u64,
    /// When the reply was complete, host monotonic clock, nanoseconds.
    pub received_mono_ns: u64,
    /// Best estimate of when the indicator sampled the value, nanoseconds (monotonic).
    pub sample_mono_ns: u64,
}

/// `/indicator/fault`: one failed poll.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FaultMsg {
    /// timeout, bad_crc, decode, exception, invalid_status or port_lost.
    pub kind: String,
    /// The fault in words.
    pub message: String,
    /// When the failed poll started, host monotonic clock, nanoseconds.
    pub from_mono_ns: u64,
    /// When it was known to have failed, nanoseconds (monotonic).
    pub to_mono_ns: u64,
}

/// `/robot/step`: a pose commanded, reached, or not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StepMsg {
    /// Index of the pose in the plan.
    pub pose_index: usize,
    /// Command number written to the controller (0 when none was).
    pub command: u64,
    /// What happened.
    pub event: StepEvent,
    /// The commanded joint angles, degrees.
    pub target_deg: Vec<f64>,
    /// When it happened, host monotonic clock, nanoseconds.
    pub t_mono_ns: u64,
    /// Why, for a failure or a pose given up.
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
    /// Index of the point in the run (0, 1, ...).
    pub index: usize,
    /// Index of its pose in the plan.
    pub pose_index: usize,
    /// Session id (see `/run`).
    pub session: String,
    /// Windows measured at this pose before this one was good.
    pub attempt: u32,
    /// The plan's pose group of this pose (see `RunMsg::pose_groups`); absent in older logs.
    #[serde(default)]
    pub group: Option<usize>,
    /// The robot time the run had cost when this point was stored (see [`CellTimeMsg`]),
    /// s; absent in older logs.
    #[serde(default)]
    pub cell_time_s: Option<f64>,
    /// The averaged window: joints, cable length, their spreads and time span.
    #[serde(flatten)]
    pub measured: Measured,
}

/// `/sync/disturbance`: a window that was measured again.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct DisturbanceMsg<'a> {
    /// Index of the pose in the plan.
    pub pose_index: usize,
    /// Window number at this pose (1 for the first).
    pub attempt: u32,
    /// Why the window was not stored.
    pub reason: &'a crate::measure::Disturbance,
}

/// `/progress`.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct ProgressMsg {
    /// Points stored so far.
    pub done: usize,
    /// Points planned.
    pub total: usize,
    /// Points per second over the run so far.
    pub rate_per_s: f64,
    /// Estimated seconds to the end of the plan.
    pub eta_s: Option<f64>,
    /// Robot time the run has cost so far, s (see [`CellTimeMsg`]).
    pub cell_time_s: f64,
    /// The online calibration's predicted position sigma over the workspace, mm.
    pub predicted_sigma_mm: Option<f64>,
    /// The sigma the run stops at (`--until-sigma`), mm.
    pub sigma_target_mm: Option<f64>,
    /// The robot time still needed to reach it at the pace so far, s.
    pub time_to_target_s: Option<f64>,
}

/// The MCAP metadata record of a simulated run that holds its hidden truth (key
/// [`SIM_TRUTH_KEY`], a [`SimTruth`] as JSON): what `calibrate` measures a calibration
/// against, never what it fits.
pub const SIM_TRUTH_METADATA: &str = "sim_truth";

/// The key of [`SIM_TRUTH_METADATA`]'s JSON.
pub const SIM_TRUTH_KEY: &str = "json";

/// What a simulated cell really is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SimTruth {
    /// The true arm as a robot file (TOML), with its joint errors.
    pub robot_toml: String,
    /// The true cable anchor, base frame, mm.
    pub anchor_mm: [f64; 3],
    /// The true cable attachment point, flange frame, mm.
    pub tool_mm: [f64; 3],
}

/// The robot time a run cost, on the controller's clock (EGM's `tm`): from the first
/// command to the last point stored, split into what the robot was doing. The parts add up
/// to the total.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CellTimeMsg {
    /// From the first command to the end of the last point's window, s.
    pub total_s: f64,
    /// From the previous point (or the first command) to RAPID's `done`: commanding, the
    /// motion and the controller's own standstill wait, s.
    pub moving_s: f64,
    /// From `done` to the opening of the first window: the daemon's standstill check, s.
    pub settling_s: f64,
    /// The windows that became points, s.
    pub measuring_s: f64,
    /// Windows that were disturbed and the settling again after them, and poses given up, s.
    pub remeasuring_s: f64,
    /// `controller` (EGM's `tm`), or `host` where the controller's clock did not advance.
    pub clock: String,
}

/// `/diagnostics`: fault and sequence counters since the start of the run, written at
/// every file split and at the end.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DiagnosticsMsg {
    /// EGM stream counters.
    pub egm: EgmCounts,
    /// Indicator counters.
    pub indicator: IndicatorCounts,
    /// RWS client counters.
    pub rws: RwsCounts,
    /// Points stored so far.
    pub points: usize,
    /// Windows measured again after a disturbance.
    pub remeasured: u64,
    /// Poses given up.
    pub poses_failed: usize,
    /// The robot time the run has cost so far (absent in logs written before it was kept).
    #[serde(default)]
    pub cell_time: Option<CellTimeMsg>,
    /// Why the run stopped (the plan done, a sigma target or a robot-time bound met, a stop
    /// requested): in the run's last message, or once a stop rule is met.
    #[serde(default)]
    pub stop_reason: Option<String>,
    /// The online calibration's latest predicted position sigma, mm.
    #[serde(default)]
    pub predicted_sigma_mm: Option<f64>,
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
    /// Polls without a reply in time.
    pub timeouts: u64,
    /// Replies with a wrong CRC (dropped).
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
    /// HTTP requests sent.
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

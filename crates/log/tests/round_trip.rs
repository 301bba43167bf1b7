//! The log format end to end: one message of every topic written by the daemon's own writer
//! and read back by the calibration's reader, a file cut inside a chunk, and every message
//! checked against the JSON Schema its channel declares.

use cablecal_log::measure::{Disturbance, Measured, WindowOptions};
use cablecal_log::reader::{RawEvent, read_log};
use cablecal_log::recorder::{FileHead, RecorderOptions};
use cablecal_log::records::*;
use cablecal_log::writer::LogWriter;
use serde_json::{Value, json};
use std::path::Path;
use std::time::Duration;

fn window() -> WindowOptions {
    WindowOptions {
        settle_spread_deg: 0.01,
        settle_window_ns: 200_000_000,
        window_ns: 300_000_000,
        max_length_std_mm: 0.05,
        max_stream_gap_ns: 50_000_000,
        min_egm_samples: 10,
        min_readings: 5,
        joints: 6,
        target_tolerance_deg: 0.0,
    }
}

fn run_msg() -> RunMsg {
    RunMsg {
        session: "s1".into(),
        software_version: "test".into(),
        file_index: 0,
        first_pose: 0,
        poses_deg: vec![vec![0.0, 10.0, -5.0, 0.0, 30.0, 0.0]],
        window: window(),
        resumed_from: Some("earlier.mcap".into()),
        robot_toml: "[robot]\n".into(),
        tool_mm: Some([0.0, 0.0, 12.5]),
        anchor_mm: Some([600.0, -200.0, 0.0]),
        tares: Some(1),
        pose_groups: vec![0],
    }
}

fn egm(seq: u32) -> EgmMsg {
    EgmMsg {
        seq,
        tm_ms: 4 * seq,
        t_mono_ns: 1_000 + u64::from(seq),
        robot_time_s: Some(12.5),
        joints_deg: vec![0.0, 10.0, -5.0, 0.0, 30.0, 0.0],
        planned_deg: vec![0.0, 10.0, -5.0, 0.0, 30.0, 0.0],
        motor: "MOTORS_ON".into(),
        rapid: "RAPID_RUNNING".into(),
        mci: "MCI_RUNNING".into(),
        gap_before: true,
    }
}

fn length(seq: u64) -> LengthMsg {
    LengthMsg {
        seq,
        value: 512.25,
        unit: "mm".into(),
        registers: vec![1, 2],
        sent_mono_ns: 10,
        received_mono_ns: 20,
        sample_mono_ns: 15,
    }
}

fn fault() -> FaultMsg {
    FaultMsg {
        kind: "timeout".into(),
        message: "no reply".into(),
        from_mono_ns: 30,
        to_mono_ns: 40,
    }
}

fn step(event: StepEvent) -> StepMsg {
    StepMsg {
        pose_index: 0,
        command: 1,
        event,
        target_deg: vec![0.0, 10.0, -5.0, 0.0, 30.0, 0.0],
        t_mono_ns: 50,
        message: Some("why".into()),
    }
}

fn point(index: usize) -> PointMsg {
    PointMsg {
        index,
        pose_index: index,
        session: "s1".into(),
        attempt: 1,
        group: Some(index % 3),
        cell_time_s: Some(index as f64 * 5.0),
        measured: Measured {
            joints_deg: vec![0.0, 10.0, -5.0, 0.0, 30.0, 0.0],
            joints_std_deg: vec![0.001; 6],
            length: 512.25,
            length_std: 0.003,
            egm_samples: 75,
            readings: 30,
            start_mono_ns: 100,
            end_mono_ns: 400,
            first_seq: 7,
            last_seq: 82,
            robot_time_s: Some([1.0, 1.3]),
        },
    }
}

fn diagnostics() -> DiagnosticsMsg {
    DiagnosticsMsg {
        points: 1,
        remeasured: 2,
        poses_failed: 3,
        cell_time: Some(cablecal_log::records::CellTimeMsg {
            total_s: 10.0,
            moving_s: 6.0,
            settling_s: 1.0,
            measuring_s: 2.0,
            remeasuring_s: 1.0,
            clock: "controller".into(),
        }),
        ..DiagnosticsMsg::default()
    }
}

fn clock() -> ClockMsg {
    ClockMsg {
        offset_ms: 1.5,
        drift_ppm: -3.0,
        samples: 10,
        buckets: 2,
    }
}

fn progress() -> ProgressMsg {
    ProgressMsg {
        done: 1,
        total: 2,
        rate_per_s: 0.5,
        eta_s: Some(2.0),
        cell_time_s: 4.5,
        predicted_sigma_mm: Some(0.003),
        sigma_target_mm: Some(0.002),
        time_to_target_s: Some(100.0),
    }
}

const DISTURBANCE: Disturbance = Disturbance::LengthSpread { std_mm: 0.2 };

/// One message of each of Foxglove's channels.
fn foxglove_messages() -> Vec<(Topic, Value)> {
    use cablecal_log::foxglove::*;
    let t = Time::from_ns(1_765_000_000_123_456_789);
    let v3 = Vector3::from_mm([1.0, 2.0, 3.0]);
    let color = Color {
        r: 1.0,
        g: 0.5,
        b: 0.0,
        a: 1.0,
    };
    let pose = Pose {
        position: v3,
        orientation: Quaternion::IDENTITY,
    };
    let mut entity = SceneEntity::new(t, "base_link", "cable");
    entity.spheres.push(SpherePrimitive {
        pose,
        size: v3,
        color,
    });
    entity.lines.push(LinePrimitive {
        kind: 0,
        pose,
        thickness: 0.002,
        scale_invariant: false,
        points: vec![v3, v3],
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    });
    entity.metadata.push(KeyValuePair {
        key: "k".into(),
        value: "v".into(),
    });
    let value = |m: &dyn erased::Json| m.value();
    vec![
        (
            Topic::JointStates,
            value(&JointStates {
                timestamp: t,
                joints: vec![JointState {
                    name: "joint_1".into(),
                    position: 0.5,
                }],
            }),
        ),
        (
            Topic::Tf,
            value(&FrameTransforms {
                transforms: vec![FrameTransform {
                    timestamp: t,
                    parent_frame_id: "base_link".into(),
                    child_frame_id: "link_1".into(),
                    translation: v3,
                    rotation: Quaternion::IDENTITY,
                }],
            }),
        ),
        (
            Topic::Scene,
            value(&SceneUpdate {
                deletions: [],
                entities: vec![entity],
            }),
        ),
        (
            Topic::Log,
            value(&Log::new(1, LogLevel::Warning, "pose 3 given up")),
        ),
        (
            Topic::RobotDescription,
            value(&RobotDescription::urdf("<robot name=\"r\"/>")),
        ),
    ]
}

/// One message of every topic (the run message aside), as the daemon serialises them.
fn every_message() -> Vec<(Topic, Value)> {
    let v = |m: &dyn erased::Json| m.value();
    let disturbance = DisturbanceMsg {
        pose_index: 0,
        attempt: 1,
        reason: &DISTURBANCE,
    };
    let out = vec![
        (Topic::Egm, v(&egm(1))),
        (Topic::Length, v(&length(1))),
        (Topic::Fault, v(&fault())),
        (Topic::Step, v(&step(StepEvent::GivenUp))),
        (Topic::Point, v(&point(0))),
        (Topic::Disturbance, v(&disturbance)),
        (Topic::Diagnostics, v(&diagnostics())),
        (Topic::Clock, v(&clock())),
        (Topic::Progress, v(&progress())),
    ];
    let mut out = out;
    out.extend(foxglove_messages());
    let mut topics: Vec<Topic> = out.iter().map(|(t, _)| *t).collect();
    topics.push(Topic::Run);
    topics.sort();
    let mut all = Topic::ALL.to_vec();
    all.sort();
    assert_eq!(topics, all, "a topic without a sample message");
    out
}

mod erased {
    /// Serialises any message to a JSON value (object-safe).
    pub(super) trait Json {
        fn value(&self) -> serde_json::Value;
    }
    impl<T: serde::Serialize> Json for T {
        fn value(&self) -> serde_json::Value {
            serde_json::to_value(self).unwrap()
        }
    }
}

fn options() -> RecorderOptions {
    RecorderOptions {
        compression: Some(mcap::Compression::Zstd),
        flush_interval: Duration::ZERO,
        split_bytes: None,
        split_after: None,
    }
}

fn head() -> FileHead {
    FileHead {
        metadata: vec![("cablecal".into(), [("k".into(), "v".into())].into())],
        attachments: vec![cablecal_log::recorder::HeadAttachment {
            name: "acquire.toml".into(),
            media_type: "application/toml".into(),
            text: "[acquire]\n".to_string(),
        }],
    }
}

/// Writes a log of `run`, the raw messages, then `points` points, each batch of raw
/// messages and each point in a chunk of its own.
fn write_log(path: &Path, points: usize) {
    let mut w = LogWriter::start(path, options(), head(), &run_msg()).unwrap();
    w.write(Topic::Egm, 1, 1, &egm(1)).unwrap();
    w.write(Topic::Length, 2, 2, &length(1)).unwrap();
    w.write(Topic::Fault, 3, 3, &fault()).unwrap();
    w.write(Topic::Step, 4, 4, &step(StepEvent::Done)).unwrap();
    w.write(Topic::Diagnostics, 5, 5, &diagnostics()).unwrap();
    for k in 0..points {
        w.hand_over().unwrap();
        w.write(Topic::Point, 10 + k as u64, 10, &point(k)).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_written_log_reads_back_message_for_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("round.mcap");
    write_log(&path, 3);
    let log = read_log(&std::fs::read(&path).unwrap(), true).unwrap();
    assert_eq!(log.run, Some(run_msg()));
    assert_eq!(log.points, vec![point(0), point(1), point(2)]);
    assert_eq!(log.diagnostics, Some(diagnostics()));
    assert_eq!(
        log.raw,
        vec![
            RawEvent::Egm(egm(1)),
            RawEvent::Length(length(1)),
            RawEvent::Fault(fault()),
            RawEvent::Step(step(StepEvent::Done)),
        ]
    );
    assert_eq!(log.cut_off, None);
    assert_eq!(log.counts["/sync/point"], 3);
}

/// Review item 28: a restart read and parsed every log of its directory whole to find its
/// plan (15 ms per MB, so a few GB of old logs would pass systemd's start timeout). The plan
/// is now read from each log's head only.
#[test]
fn the_plan_of_a_log_is_read_from_its_head_alone() {
    struct Counting<R>(R, u64);
    impl<R: std::io::Read> std::io::Read for Counting<R> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.0.read(buf)?;
            self.1 += n as u64;
            Ok(n)
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.mcap");
    write_log(&path, 6000);
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(size > 1 << 20, "{size} bytes");
    let mut source = Counting(std::fs::File::open(&path).unwrap(), 0);
    let run = cablecal_log::reader::read_run(&mut source).unwrap();
    assert_eq!(run, Some(run_msg()));
    assert!(source.1 <= 64 * 1024, "read {} of {size} bytes", source.1);
    // Not a log, or a log cut before its /run message is whole: none, and no error.
    let bytes = std::fs::read(&path).unwrap();
    for cut in [&b"not a log"[..], &bytes[..40], &[][..]] {
        assert_eq!(cablecal_log::reader::read_run(cut).unwrap(), None);
    }
}

#[test]
fn a_log_cut_inside_a_chunk_keeps_what_precedes_the_cut() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    write_log(&path, 40);
    let bytes = std::fs::read(&path).unwrap();
    let whole = read_log(&bytes, false).unwrap().points.len();
    assert_eq!(whole, 40);
    // Cut three quarters into the data section (the footer says where the summary
    // starts): inside some chunk of points.
    let footer = bytes.len() - 8 - 20;
    let summary_start = u64::from_le_bytes(bytes[footer..footer + 8].try_into().unwrap());
    let cut = &bytes[..summary_start as usize * 3 / 4];
    let log = read_log(cut, false).unwrap();
    assert!(
        log.cut_off.is_some(),
        "the cut is reported: {} of {} bytes, {} points",
        cut.len(),
        bytes.len(),
        log.points.len()
    );
    assert!(
        !log.points.is_empty() && log.points.len() < whole,
        "{} points kept",
        log.points.len()
    );
    assert_eq!(
        log.points,
        (0..log.points.len()).map(point).collect::<Vec<_>>()
    );
    assert_eq!(log.run, Some(run_msg()));
}

/// Whether `value` conforms to `schema` (the subset of JSON Schema the derived schemas
/// use: type, properties, required, items, prefixItems, oneOf/anyOf, enum, const), and
/// whether the schema names every key the value has. Returns the first problem.
fn conforms(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
    if schema == &Value::Bool(true) {
        return Ok(());
    }
    for key in ["oneOf", "anyOf"] {
        if let Some(alts) = schema[key].as_array() {
            let problems: Vec<String> = alts
                .iter()
                .filter_map(|s| conforms(s, value, at).err())
                .collect();
            if problems.len() == alts.len() {
                return Err(format!("{at}: matches no alternative: {problems:?}"));
            }
        }
    }
    if let Some(options) = schema["enum"].as_array()
        && !options.contains(value)
    {
        return Err(format!("{at}: {value} not in {options:?}"));
    }
    if let Some(c) = schema.get("const")
        && c != value
    {
        return Err(format!("{at}: {value} is not {c}"));
    }
    check_type(schema, value, at)?;
    if let Some(object) = value.as_object()
        && schema.get("properties").is_some()
    {
        let props = schema["properties"].as_object().unwrap();
        for (k, v) in object {
            let sub = props
                .get(k)
                .ok_or_else(|| format!("{at}.{k}: not in the schema"))?;
            conforms(sub, v, &format!("{at}.{k}"))?;
        }
        for r in schema["required"].as_array().into_iter().flatten() {
            let r = r.as_str().unwrap();
            if !object.contains_key(r) {
                return Err(format!("{at}.{r}: required but missing"));
            }
        }
    }
    if let Some(items) = value.as_array() {
        let prefix = schema["prefixItems"].as_array();
        for (k, item) in items.iter().enumerate() {
            let sub = prefix
                .and_then(|p| p.get(k))
                .or(schema.get("items"))
                .ok_or_else(|| format!("{at}: array without items in the schema"))?;
            conforms(sub, item, &format!("{at}[{k}]"))?;
        }
    }
    Ok(())
}

fn check_type(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
    let types: Vec<&str> = match &schema["type"] {
        Value::String(t) => vec![t.as_str()],
        Value::Array(ts) => ts.iter().filter_map(|t| t.as_str()).collect(),
        _ => return Ok(()),
    };
    let ok = types.iter().any(|t| match *t {
        "object" => value.is_object(),
        "array" => value.is_array(),
        "string" => value.is_string(),
        "boolean" => value.is_boolean(),
        "null" => value.is_null(),
        "number" => value.is_number(),
        "integer" => value.is_u64() || value.is_i64(),
        _ => false,
    });
    if ok {
        Ok(())
    } else {
        Err(format!("{at}: {value} is not {types:?}"))
    }
}

#[test]
fn every_message_conforms_to_its_channel_schema_and_the_schema_names_no_absent_field() {
    let mut messages = every_message();
    messages.push((Topic::Run, serde_json::to_value(run_msg()).unwrap()));
    for (topic, value) in messages {
        let (_, text) = topic.schema();
        let schema: Value = serde_json::from_str(&text).unwrap();
        assert!(
            !text.contains("$ref"),
            "{}: subschemas are inline",
            topic.name()
        );
        conforms(&schema, &value, topic.name()).unwrap();
        // Every property of the project's own schemas appears in the message: the reader of
        // a log can rely on it (the independent MCAP check does). Foxglove's schemas have
        // optional fields the project does not fill.
        if topic.is_foxglove() {
            continue;
        }
        for key in schema["properties"].as_object().unwrap().keys() {
            assert!(value.get(key).is_some(), "{}: {key} missing", topic.name());
        }
    }
}

#[test]
fn the_schema_check_catches_a_field_the_schema_lacks() {
    let (_, text) = Topic::Progress.schema();
    let schema: Value = serde_json::from_str(&text).unwrap();
    let mut value = serde_json::to_value(progress()).unwrap();
    assert!(conforms(&schema, &value, "/progress").is_ok());
    value["extra_field"] = json!(1);
    assert!(conforms(&schema, &value, "/progress").is_err());
    let mut wrong = serde_json::to_value(progress()).unwrap();
    wrong["done"] = json!("one");
    assert!(conforms(&schema, &wrong, "/progress").is_err());
}

#[test]
fn step_events_are_serialised_by_name() {
    let v = serde_json::to_value(step(StepEvent::GivenUp)).unwrap();
    assert_eq!(v["event"], "given_up");
    let back: StepMsg = serde_json::from_value(v).unwrap();
    assert_eq!(back.event, StepEvent::GivenUp);
}

#[test]
fn single_byte_damage_anywhere_reads_or_is_refused_never_aborts() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.mcap");
    write_log(&path, 30);
    let bytes = std::fs::read(&path).unwrap();
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let (mut read, mut refused, mut cut) = (0, 0, 0);
    for _ in 0..3000 {
        let mut damaged = bytes.clone();
        let at = (next() % damaged.len() as u64) as usize;
        match next() % 3 {
            0 => damaged[at] ^= 1 << (next() % 8),
            1 => damaged[at] = next() as u8,
            _ => damaged[at] = 0xff,
        }
        match read_log(&damaged, true) {
            Ok(log) => {
                read += 1;
                cut += usize::from(log.cut_off.is_some());
                assert!(log.points.len() <= 30);
            }
            Err(_) => refused += 1,
        }
    }
    assert!(read > 0 && refused > 0 && cut > 0, "{read} {refused} {cut}");
}

/// A log whose controller reported `done` for a pose that is no longer the one measured
/// (a stale reply after a give-up): the live loop ignored it, and so does re-derivation.
#[test]
fn rederivation_ignores_a_stale_done_as_the_live_loop_did() {
    use cablecal_log::reader::rederive;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stale.mcap");
    let mut run = run_msg();
    run.poses_deg = vec![vec![0.0; 6], vec![1.0; 6]];
    let mut w = LogWriter::start(&path, options(), head(), &run).unwrap();
    let step = |pose: usize, event: StepEvent, t: u64| StepMsg {
        pose_index: pose,
        command: pose as u64 + 1,
        event,
        target_deg: vec![0.0; 6],
        t_mono_ns: t,
        message: None,
    };
    let ms = 1_000_000u64;
    w.write(Topic::Step, 0, 0, &step(0, StepEvent::Commanded, 0))
        .unwrap();
    w.write(Topic::Step, 0, 0, &step(0, StepEvent::GivenUp, ms))
        .unwrap();
    w.write(Topic::Step, 0, 0, &step(1, StepEvent::Commanded, 2 * ms))
        .unwrap();
    // Pose 0's late `done` arrives while pose 1 is moving; then streams of a still robot.
    w.write(Topic::Step, 0, 0, &step(0, StepEvent::Done, 3 * ms))
        .unwrap();
    for k in 0..400u64 {
        let t = 3 * ms + k * ms;
        let mut e = egm(k as u32 + 1);
        e.t_mono_ns = t;
        e.gap_before = false;
        w.write(Topic::Egm, t, t, &e).unwrap();
        let mut l = length(k);
        l.sample_mono_ns = t;
        l.received_mono_ns = t;
        w.write(Topic::Length, t, t, &l).unwrap();
    }
    w.finish().unwrap();
    let log = read_log(&std::fs::read(&path).unwrap(), true).unwrap();
    assert_eq!(
        rederive(&log),
        Vec::new(),
        "no window begins on a stale done"
    );
}

/// Every property of `schema` (recursively) that lacks a description, and every array
/// without `items`; a serde tag (a `const`) explains itself.
fn undocumented(schema: &Value, at: &str, out: &mut Vec<String>) {
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        for (k, v) in props {
            if v.get("description").is_none() && v.get("const").is_none() {
                out.push(format!("{at}.{k}"));
            }
            undocumented(v, &format!("{at}.{k}"), out);
        }
    }
    if schema.get("type") == Some(&json!("array"))
        && schema.get("items").is_none()
        && schema.get("prefixItems").is_none()
    {
        out.push(format!("{at}: an array without items"));
    }
    for key in ["items", "oneOf", "anyOf"] {
        match schema.get(key) {
            Some(Value::Array(subs)) => subs.iter().for_each(|s| undocumented(s, at, out)),
            Some(sub) => undocumented(sub, &format!("{at}[]"), out),
            None => {}
        }
    }
}

#[test]
fn every_field_of_the_projects_schemas_says_what_it_is_and_its_unit() {
    let mut missing = Vec::new();
    for topic in Topic::ALL.into_iter().filter(|t| !t.is_foxglove()) {
        let (_, text) = topic.schema();
        undocumented(
            &serde_json::from_str(&text).unwrap(),
            topic.name(),
            &mut missing,
        );
    }
    assert!(missing.is_empty(), "undocumented: {missing:?}");
}

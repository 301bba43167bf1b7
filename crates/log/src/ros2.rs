//! ROS 2 bags in MCAP (the `ros2` profile): the joint stream as `sensor_msgs/msg/JointState`
//! and the cable length as `std_msgs/msg/Float64`, CDR-encoded with `ros2msg` schemas, so
//! `ros2 bag info/play` and ROS tools read a cell's recording; and the reading of such a
//! bag back into timed joint and length samples.
//!
//! Units are ROS's (REP 103): joint positions in radians, the cable length in metres.
//! CDR here is XCDR1 little-endian (encapsulation `00 01 00 00`), each primitive aligned to
//! its size from the start of the payload after the encapsulation header.

use crate::cdr::CdrWriter;
use crate::records::{EgmMsg, LengthMsg, RunMsg, Topic};
use crate::ros2_static::{
    DESCRIPTION_TOPIC, RUN_KEY, RUN_METADATA, STRING, STRING_DEFINITION, StaticFrame, TF_MESSAGE,
    TF_STATIC_TOPIC, bag_run, encode_string, encode_tf_message, guessed_frames,
    tf_message_definition, urdf_of,
};
use std::collections::BTreeMap;
use std::io::Cursor;

pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
pub const FLOAT64: &str = "std_msgs/msg/Float64";
/// The topics `export` writes.
pub const JOINT_TOPIC: &str = "/joint_states";
pub const LENGTH_TOPIC: &str = "/cable_length";

/// `sensor_msgs/msg/JointState` with the definitions it depends on, as `ros2msg`.
const JOINT_STATE_DEFINITION: &str = "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const FLOAT64_DEFINITION: &str = "float64 data\n";

/// A ROS 2 bag that cannot be written or read; the message says what and where.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct Ros2Error(pub String);

/// A CDR payload being read; every read checks the bounds.
struct CdrReader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> CdrReader<'a> {
    fn new(data: &'a [u8]) -> Result<Self, String> {
        match data.get(..4) {
            Some([0, 1, _, _]) => Ok(CdrReader { data, at: 4 }),
            Some(h) => Err(format!("not little-endian CDR (encapsulation {h:?})")),
            None => Err("shorter than a CDR header".into()),
        }
    }
    fn take(&mut self, align: usize, n: usize) -> Result<&'a [u8], String> {
        while !(self.at - 4).is_multiple_of(align) {
            self.at += 1;
        }
        let end = self.at.checked_add(n).filter(|&e| e <= self.data.len());
        let end = end.ok_or_else(|| format!("ends inside a field at byte {}", self.at))?;
        let out = &self.data[self.at..end];
        self.at = end;
        Ok(out)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4, 4)?.try_into().unwrap_or([0; 4]),
        ))
    }
    fn i32(&mut self) -> Result<i32, String> {
        Ok(i32::from_le_bytes(
            self.take(4, 4)?.try_into().unwrap_or([0; 4]),
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(
            self.take(8, 8)?.try_into().unwrap_or([0; 8]),
        ))
    }
    fn count(&mut self) -> Result<usize, String> {
        let n = self.u32()? as usize;
        // Every element takes at least one byte: a count beyond the payload is corrupt.
        if n > self.data.len() {
            return Err(format!(
                "a sequence of {n} elements in {} bytes",
                self.data.len()
            ));
        }
        Ok(n)
    }
    fn string(&mut self) -> Result<String, String> {
        let n = self.count()?;
        let bytes = self.take(1, n)?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        String::from_utf8(text.to_vec()).map_err(|_| "a string that is not UTF-8".to_string())
    }
    fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.count()?;
        (0..n).map(|_| self.f64()).collect()
    }
}

/// A decoded `sensor_msgs/msg/JointState` (velocity and effort dropped).
#[derive(Debug, Clone, PartialEq)]
pub struct JointStateMsg {
    pub stamp_ns: u64,
    pub frame_id: String,
    pub names: Vec<String>,
    /// Radians.
    pub positions: Vec<f64>,
}

/// CDR of a `sensor_msgs/msg/JointState` (no velocities or efforts).
pub fn encode_joint_state(stamp_ns: u64, names: &[String], positions_rad: &[f64]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.stamp(stamp_ns);
    w.string("");
    w.u32(names.len() as u32);
    for n in names {
        w.string(n);
    }
    w.f64s(positions_rad);
    w.f64s(&[]);
    w.f64s(&[]);
    w.0
}

pub fn decode_joint_state(data: &[u8]) -> Result<JointStateMsg, String> {
    let mut r = CdrReader::new(data)?;
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    let frame_id = r.string()?;
    let n = r.count()?;
    let names = (0..n).map(|_| r.string()).collect::<Result<Vec<_>, _>>()?;
    let positions = r.f64s()?;
    // Velocities and efforts: read to know the message is whole, then dropped.
    r.f64s()?;
    r.f64s()?;
    if sec < 0 || nanosec >= 1_000_000_000 {
        return Err(format!("stamp {sec} s {nanosec} ns is not a time"));
    }
    Ok(JointStateMsg {
        stamp_ns: sec as u64 * 1_000_000_000 + nanosec as u64,
        frame_id,
        names,
        positions,
    })
}

/// CDR of a `std_msgs/msg/Float64`.
pub fn encode_float64(v: f64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.f64(v);
    w.0
}

pub fn decode_float64(data: &[u8]) -> Result<f64, String> {
    CdrReader::new(data)?.f64()
}

/// Metres per unit of the indicator's reading.
fn metres_per(unit: &str) -> Result<f64, Ros2Error> {
    match unit {
        "mm" => Ok(1e-3),
        "m" => Ok(1.0),
        "um" | "µm" => Ok(1e-6),
        other => Err(Ros2Error(format!(
            "cable length in unit {other:?}: mm, m or um expected"
        ))),
    }
}

/// Channel metadata key of the window settings (`WindowOptions` as JSON).
pub const WINDOW_KEY: &str = "cablecal.window";

/// The window settings of the log's `/run` message, if it has one.
/// What `export` wrote.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ExportCounts {
    pub joint_states: u64,
    pub lengths: u64,
    /// Messages of the log that did not parse (counted, skipped).
    pub skipped: u64,
    /// Where and why the log ended early (a cut-off or damaged file), if it did.
    pub cut_off: Option<String>,
}

fn mcap_err(e: mcap::McapError) -> Ros2Error {
    Ros2Error(e.to_string())
}

/// A bag being written, with its two channels.
struct BagWriter {
    w: mcap::Writer<Cursor<Vec<u8>>>,
    joints: u16,
    lengths: u16,
}

impl BagWriter {
    /// A new bag. The run's window settings (if known) travel with the length channel, so
    /// that `calibrate` finds the same points in the bag as the daemon did in the run; the
    /// run itself, its URDF and its guessed frames are written first (see
    /// [`crate::ros2_static`]), at the run's start time.
    fn new(run: Option<&(RunMsg, u64)>, urdf: Option<&str>) -> Result<BagWriter, Ros2Error> {
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("cablecal ", env!("CARGO_PKG_VERSION")))
            .create(Cursor::new(Vec::new()))
            .map_err(mcap_err)?;
        if let Some((r, _)) = run {
            let json = serde_json::to_string(r).map_err(|e| Ros2Error(e.to_string()))?;
            let metadata = mcap::records::Metadata {
                name: RUN_METADATA.into(),
                metadata: BTreeMap::from([(RUN_KEY.to_string(), json)]),
            };
            w.write_metadata(&metadata).map_err(mcap_err)?;
        }
        let js = w
            .add_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.as_bytes())
            .map_err(mcap_err)?;
        let fs = w
            .add_schema(FLOAT64, "ros2msg", FLOAT64_DEFINITION.as_bytes())
            .map_err(mcap_err)?;
        let joints = w
            .add_channel(js, JOINT_TOPIC, "cdr", &BTreeMap::new())
            .map_err(mcap_err)?;
        let mut meta = BTreeMap::new();
        if let Some((r, _)) = run {
            let json = serde_json::to_string(&r.window).unwrap_or_default();
            meta.insert(WINDOW_KEY.to_string(), json);
        }
        let lengths = w
            .add_channel(fs, LENGTH_TOPIC, "cdr", &meta)
            .map_err(mcap_err)?;
        let mut bag = BagWriter { w, joints, lengths };
        let start = run.map_or(0, |r| r.1);
        bag.write_static(start, urdf, run.map(|r| guessed_frames(&r.0)))?;
        Ok(bag)
    }

    /// One latched message on a channel of its own.
    fn write_once(
        &mut self,
        topic: &str,
        (schema, definition): (&str, &str),
        time_ns: u64,
        data: &[u8],
    ) -> Result<(), Ros2Error> {
        let s = self
            .w
            .add_schema(schema, "ros2msg", definition.as_bytes())
            .map_err(mcap_err)?;
        let c = self
            .w
            .add_channel(s, topic, "cdr", &BTreeMap::new())
            .map_err(mcap_err)?;
        self.write(c, 0, time_ns, data)
    }

    /// `/robot_description` and `/tf_static`, when there is something to say.
    fn write_static(
        &mut self,
        time_ns: u64,
        urdf: Option<&str>,
        frames: Option<Vec<StaticFrame>>,
    ) -> Result<(), Ros2Error> {
        if let Some(text) = urdf {
            let data = encode_string(text);
            self.write_once(
                DESCRIPTION_TOPIC,
                (STRING, STRING_DEFINITION),
                time_ns,
                &data,
            )?;
        }
        if let Some(frames) = frames.filter(|f| !f.is_empty()) {
            let data = encode_tf_message(time_ns, &frames);
            let tf = tf_message_definition();
            self.write_once(TF_STATIC_TOPIC, (TF_MESSAGE, &tf), time_ns, &data)?;
        }
        Ok(())
    }

    fn write(
        &mut self,
        channel: u16,
        seq: u32,
        time_ns: u64,
        data: &[u8],
    ) -> Result<(), Ros2Error> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: seq,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.w
            .write_to_known_channel(&header, data)
            .map_err(mcap_err)
    }

    fn finish(mut self) -> Result<Vec<u8>, Ros2Error> {
        self.w.finish().map_err(mcap_err)?;
        Ok(self.w.into_inner().into_inner())
    }
}

/// One log message as a bag message (channel, CDR payload, time), counted in `counts`;
/// `None` for the log's other topics and for messages that do not parse (counted).
fn bag_message(
    m: &mcap::Message<'_>,
    bag: &BagWriter,
    joint_names: &[String],
    counts: &mut ExportCounts,
) -> Result<Option<(u16, Vec<u8>, u64)>, Ros2Error> {
    let out = match Topic::from_name(&m.channel.topic) {
        Some(Topic::Egm) => serde_json::from_slice::<EgmMsg>(&m.data).ok().map(|e| {
            let rad: Vec<f64> = e.joints_deg.iter().map(|d| d.to_radians()).collect();
            let names = &joint_names[..joint_names.len().min(rad.len())];
            counts.joint_states += 1;
            (
                bag.joints,
                encode_joint_state(m.log_time, names, &rad),
                m.log_time,
            )
        }),
        Some(Topic::Length) => match serde_json::from_slice::<LengthMsg>(&m.data) {
            Ok(l) => {
                counts.lengths += 1;
                let metres = l.value * metres_per(&l.unit)?;
                Some((bag.lengths, encode_float64(metres), m.publish_time))
            }
            Err(_) => None,
        },
        _ => return Ok(None),
    };
    if out.is_none() {
        counts.skipped += 1;
    }
    Ok(out)
}

/// The ROS 2 bag of an `acquire` log (its bytes): every EGM message as a JointState stamped
/// with the time it was received, every indicator reading as a Float64 (metres) stamped
/// with its sample time. `joint_names` names the joints (the URDF's `joint_1`, ...).
pub fn export(log: &[u8], joint_names: &[String]) -> Result<(Vec<u8>, ExportCounts), Ros2Error> {
    let sound = crate::validate::sound_part(log);
    let mut counts = ExportCounts::default();
    if sound.len() < log.len() {
        counts.cut_off = Some(format!(
            "the log ends early: {} of {} bytes are sound MCAP",
            sound.len(),
            log.len()
        ));
    }
    let stream =
        mcap::MessageStream::new_with_options(sound, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| Ros2Error(format!("not an MCAP file: {e}")))?;
    let run = crate::reader::run_of(sound);
    let urdf = urdf_of(sound);
    let mut bag = BagWriter::new(run.as_ref(), urdf.as_deref())?;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                counts.cut_off = Some(e.to_string());
                break;
            }
        };
        if let Some((channel, data, time)) = bag_message(&m, &bag, joint_names, &mut counts)? {
            let seq = (counts.joint_states + counts.lengths) as u32;
            bag.write(channel, seq, time, &data)?;
        }
    }
    Ok((bag.finish()?, counts))
}

/// Timed samples of a bag: joints (rad) and cable lengths (m), in the bag's time order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BagStreams {
    pub joints: Vec<(u64, Vec<f64>)>,
    pub lengths: Vec<(u64, f64)>,
    /// Messages on the two topics that did not decode (counted, skipped).
    pub skipped: u64,
    /// The window settings the bag carries (a bag of `acquire export-ros2`), if any.
    pub window: Option<crate::measure::WindowOptions>,
    /// The run the bag carries (a bag of `acquire export-ros2`), if any.
    pub run: Option<RunMsg>,
}

/// Whether `bytes` is an MCAP file with ROS 2 (`ros2msg`) schemas.
pub fn is_ros2_bag(bytes: &[u8]) -> bool {
    let bytes = crate::validate::sound_part(bytes);
    let Ok(stream) =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
    else {
        return false;
    };
    stream.take(16).map_while(Result::ok).any(|m| {
        m.channel
            .schema
            .as_ref()
            .is_some_and(|s| s.encoding == "ros2msg")
    })
}

/// Where the robot's joints sit in a JointState's `name` list: publishers list joints in
/// their own order (ros2_control's broadcaster, for one, not in kinematic order) and may
/// add joints of their own (a gripper's), so positions are taken by name, never by place.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
struct JointOrder {
    /// The `name` list this was made for.
    names: Vec<String>,
    /// For each robot joint, its index in `names`.
    index: Vec<usize>,
}

impl JointOrder {
    /// The order of `wanted` in `names`, or the names of `wanted` that `names` lacks.
    fn of(names: &[String], wanted: &[String]) -> Result<JointOrder, Vec<String>> {
        let mut index = Vec::with_capacity(wanted.len());
        let mut missing = Vec::new();
        for w in wanted {
            match names.iter().position(|n| n == w) {
                Some(i) => index.push(i),
                None => missing.push(w.clone()),
            }
        }
        match missing.is_empty() {
            true => Ok(JointOrder {
                names: names.to_vec(),
                index,
            }),
            false => Err(missing),
        }
    }

    /// The positions in the robot's order; `None` when `positions` is shorter than the
    /// names say (a malformed message).
    fn pick(&self, positions: &[f64]) -> Option<Vec<f64>> {
        self.index
            .iter()
            .map(|&i| positions.get(i).copied())
            .collect()
    }
}

/// The positions of `js` in the order of `wanted`, through `order` (remade when the
/// message lists its names differently from the last one). `Ok(None)`: malformed.
fn joints_by_name(
    js: &JointStateMsg,
    wanted: &[String],
    order: &mut Option<JointOrder>,
    topic: &str,
) -> Result<Option<Vec<f64>>, Ros2Error> {
    if order.as_ref().is_none_or(|o| o.names != js.names) {
        let made = JointOrder::of(&js.names, wanted).map_err(|missing| {
            Ros2Error(format!(
                "{topic}: a JointState names the joints {:?}, without {:?} of the robot file (which names {:?}); give the robot file whose joint names the bag uses",
                js.names, missing, wanted
            ))
        })?;
        *order = Some(made);
    }
    Ok(order.as_ref().and_then(|o| o.pick(&js.positions)))
}

/// Adds the length of message `m` of `length_topic` (a Float64) to `out`, and the
/// topic's window if it carries one.
fn take_length(
    out: &mut BagStreams,
    m: &mcap::Message<'_>,
    length_topic: &str,
) -> Result<(), Ros2Error> {
    let schema = m.channel.schema.as_ref().map(|s| s.name.as_str());
    if schema != Some(FLOAT64) {
        return Err(Ros2Error(format!(
            "{length_topic}: schema {schema:?}, {FLOAT64} expected"
        )));
    }
    if out.window.is_none() {
        out.window = m
            .channel
            .metadata
            .get(WINDOW_KEY)
            .and_then(|j| serde_json::from_str(j).ok());
    }
    match decode_float64(&m.data) {
        Ok(v) if v.is_finite() => out.lengths.push((m.log_time, v)),
        _ => out.skipped += 1,
    }
    Ok(())
}

/// The joint and length samples of a ROS 2 bag from `joint_topic` (JointState) and
/// `length_topic` (Float64), both timed by their log time (the recorder's clock; the
/// JointState's header stamp is the driver's, which may be another).
/// The joint positions are taken by name, in the order of `joint_names` (the robot
/// file's); a JointState without one of them is an error naming it.
pub fn read_bag(
    whole: &[u8],
    joint_topic: &str,
    length_topic: &str,
    joint_names: &[String],
) -> Result<BagStreams, Ros2Error> {
    let bytes = crate::validate::sound_part(whole);
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| Ros2Error(format!("not an MCAP file: {e}")))?;
    let mut out = BagStreams {
        run: bag_run(bytes),
        ..BagStreams::default()
    };
    let mut order: Option<JointOrder> = None;
    for m in stream {
        let Ok(m) = m else { break };
        let schema = m.channel.schema.as_ref().map(|s| s.name.as_str());
        if m.channel.topic == joint_topic {
            if schema != Some(JOINT_STATE) {
                return Err(Ros2Error(format!(
                    "{joint_topic}: schema {schema:?}, {JOINT_STATE} expected"
                )));
            }
            // Timed by the recorder's clock, as the lengths are (a Float64 has no stamp of
            // its own): a driver's header stamps may run on another clock.
            let picked = match decode_joint_state(&m.data) {
                Ok(js) => joints_by_name(&js, joint_names, &mut order, joint_topic)?
                    .map(|q| (m.log_time, q)),
                Err(_) => None,
            };
            match picked {
                Some(sample) => out.joints.push(sample),
                None => out.skipped += 1,
            }
        } else if m.channel.topic == length_topic {
            take_length(&mut out, &m, length_topic)?;
        }
    }
    if out.joints.is_empty() || out.lengths.is_empty() {
        return Err(Ros2Error(format!(
            "no {} on {joint_topic} or no {} on {length_topic} (give --joint-topic / --length-topic)",
            JOINT_STATE, FLOAT64
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::ENCAPSULATION;

    #[test]
    fn joint_states_round_trip_through_cdr_with_the_alignment_ros_uses() {
        let names: Vec<String> = (1..=6).map(|k| format!("joint_{k}")).collect();
        let q = [0.1, -0.2, 0.3, 1e-9, -3.0, 2.5];
        let bytes = encode_joint_state(1_765_000_000_123_456_789, &names, &q);
        // Header: sec, nanosec, frame_id "" (length 1, a NUL), then 6 names.
        assert_eq!(&bytes[..4], &ENCAPSULATION);
        assert_eq!(u32::from_le_bytes(bytes[12..16].try_into().unwrap()), 1);
        let back = decode_joint_state(&bytes).unwrap();
        assert_eq!(back.stamp_ns, 1_765_000_000_123_456_789);
        assert_eq!(back.names, names);
        assert_eq!(back.positions, q);
        // Doubles start at a multiple of 8 from the payload start.
        let payload = &bytes[4..];
        let at = payload
            .windows(8)
            .position(|w| w == 0.1f64.to_le_bytes())
            .unwrap();
        assert_eq!(at % 8, 0);
        assert_eq!(decode_float64(&encode_float64(0.5125)).unwrap(), 0.5125);
    }

    #[test]
    fn damaged_payloads_are_errors_not_panics() {
        let names = vec!["a".to_string()];
        let bytes = encode_joint_state(5, &names, &[1.0]);
        for cut in 0..bytes.len() {
            assert!(decode_joint_state(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut huge = bytes.clone();
        huge[16..20].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode_joint_state(&huge).is_err());
        assert!(decode_float64(&[0, 0, 0, 0, 1]).is_err());
        assert!(metres_per("furlong").is_err());
    }

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    /// A bag of JointStates listing `order`'s names with positions equal to the joint's
    /// number (joint_3 at 3.0 rad), one message per order, and one cable length.
    fn bag_of(orders: &[Vec<String>]) -> Vec<u8> {
        let mut bag = BagWriter::new(None, None).unwrap();
        for (k, order) in orders.iter().enumerate() {
            let q: Vec<f64> = order
                .iter()
                .map(|n| n.trim_start_matches(|c: char| !c.is_ascii_digit()))
                .map(|d| d.parse::<f64>().unwrap_or(99.0))
                .collect();
            let js = encode_joint_state(k as u64, order, &q);
            bag.write(bag.joints, k as u32, k as u64, &js).unwrap();
        }
        let length = encode_float64(0.5);
        bag.write(bag.lengths, 99, 9, &length).unwrap();
        bag.finish().unwrap()
    }

    #[test]
    fn joint_states_are_read_by_name_in_any_order() {
        let robot = names(&["joint_1", "joint_2", "joint_3"]);
        let bag = bag_of(&[
            names(&["joint_1", "joint_2", "joint_3"]),
            names(&["joint_3", "joint_1", "joint_2"]),
            // A publisher's own joint among the robot's is ignored.
            names(&["gripper_finger", "joint_2", "joint_3", "joint_1"]),
        ]);
        let s = read_bag(&bag, JOINT_TOPIC, LENGTH_TOPIC, &robot).unwrap();
        assert_eq!(s.skipped, 0);
        for (_, q) in &s.joints {
            assert_eq!(q, &[1.0, 2.0, 3.0]);
        }
        assert_eq!(s.joints.len(), 3);
    }

    #[test]
    fn a_joint_state_without_a_robot_joint_is_an_error_naming_it() {
        let robot = names(&["joint_1", "joint_2", "joint_3"]);
        let bag = bag_of(&[
            names(&["joint_1", "joint_2", "joint_3"]),
            names(&["joint_1", "joint_3"]),
        ]);
        let e = read_bag(&bag, JOINT_TOPIC, LENGTH_TOPIC, &robot).unwrap_err();
        assert!(
            e.0.contains("/joint_states") && e.0.contains("joint_2"),
            "{e}"
        );
        // Other names altogether: a robot file for another arm.
        let ur = names(&["shoulder_pan_joint", "elbow_joint"]);
        let e = read_bag(&bag, JOINT_TOPIC, LENGTH_TOPIC, &ur).unwrap_err();
        assert!(e.0.contains("shoulder_pan_joint"), "{e}");
    }

    #[test]
    fn a_joint_state_with_fewer_positions_than_names_is_skipped() {
        let robot = names(&["joint_1", "joint_2"]);
        let mut bag = BagWriter::new(None, None).unwrap();
        let good = encode_joint_state(1, &robot, &[1.0, 2.0]);
        let short = encode_joint_state(2, &robot, &[1.0]);
        bag.write(bag.joints, 1, 1, &good).unwrap();
        bag.write(bag.joints, 2, 2, &short).unwrap();
        bag.write(bag.lengths, 3, 3, &encode_float64(0.5)).unwrap();
        let s = read_bag(&bag.finish().unwrap(), JOINT_TOPIC, LENGTH_TOPIC, &robot).unwrap();
        assert_eq!((s.joints.len(), s.skipped), (1, 1));
    }

    /// The review's item 27: joints and lengths are paired on one clock, the recorder's,
    /// whatever the driver writes into the JointState header.
    #[test]
    fn joint_states_are_timed_by_the_recorder_like_the_lengths() {
        let robot = names(&["joint_1"]);
        let mut bag = BagWriter::new(None, None).unwrap();
        let shifted = encode_joint_state(1_000_000_000 + 5, &robot, &[1.0]);
        bag.write(bag.joints, 1, 5, &shifted).unwrap();
        bag.write(bag.lengths, 2, 6, &encode_float64(0.5)).unwrap();
        let s = read_bag(&bag.finish().unwrap(), JOINT_TOPIC, LENGTH_TOPIC, &robot).unwrap();
        assert_eq!((s.joints[0].0, s.lengths[0].0), (5, 6));
    }
}

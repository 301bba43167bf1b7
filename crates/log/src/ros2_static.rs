//! What a ROS 2 bag of a run carries beside its two streams, so that the bag stands on its
//! own: the robot's URDF on `/robot_description` (`std_msgs/msg/String`, as
//! robot_state_publisher offers it), the configured guesses of the cable anchor (in
//! `base_link`) and attachment point (in `flange`) as frames on `/tf_static`
//! (`tf2_msgs/msg/TFMessage`), and the run's `/run` record as the MCAP metadata
//! [`RUN_METADATA`], which `calibrate` reads back for the session, the guesses and the
//! plan's pose groups.

use crate::records::{RunMsg, Topic};
use base64::Engine;

/// `std_msgs/msg/String`.
pub const STRING: &str = "std_msgs/msg/String";
/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
pub const DESCRIPTION_TOPIC: &str = "/robot_description";
pub const TF_STATIC_TOPIC: &str = "/tf_static";
/// The name of the MCAP metadata record holding the run (key [`RUN_KEY`], the `/run`
/// message's JSON).
pub const RUN_METADATA: &str = "cablecal.run";
pub const RUN_KEY: &str = "run";

pub(crate) const STRING_DEFINITION: &str = "string data\n";

const SEPARATOR: &str =
    "================================================================================\n";

/// The `ros2msg` definition of TFMessage with every type it uses.
pub(crate) fn tf_message_definition() -> String {
    let parts = [
        "geometry_msgs/TransformStamped[] transforms\n",
        "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n",
        "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n",
        "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n",
        "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n",
        "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n",
        "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ];
    parts.join(&format!("\n{SEPARATOR}"))
}

/// A fixed frame: `child` at `translation_m` in `parent`, not rotated.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticFrame {
    pub parent: String,
    pub child: String,
    pub translation_m: [f64; 3],
}

/// The frames of a run's guesses: the anchor in `base_link`, the cable point in `flange`
/// (the URDF's link names), for those the run configured.
pub fn guessed_frames(run: &RunMsg) -> Vec<StaticFrame> {
    let frame = |parent: &str, child: &str, mm: [f64; 3]| StaticFrame {
        parent: parent.into(),
        child: format!("{child}_guess"),
        translation_m: mm.map(|v| v / 1000.0),
    };
    let mut out = Vec::new();
    if let Some(a) = run.anchor_mm {
        out.push(frame("base_link", "cable_anchor", a));
    }
    if let Some(t) = run.tool_mm {
        out.push(frame("flange", "cable_point", t));
    }
    out
}

/// CDR of a `std_msgs/msg/String`.
pub fn encode_string(text: &str) -> Vec<u8> {
    let mut w = crate::cdr::CdrWriter::new();
    w.string(text);
    w.0
}

/// CDR of a `tf2_msgs/msg/TFMessage` of `frames`, every one stamped `stamp_ns`.
pub fn encode_tf_message(stamp_ns: u64, frames: &[StaticFrame]) -> Vec<u8> {
    let mut w = crate::cdr::CdrWriter::new();
    w.u32(frames.len() as u32);
    for f in frames {
        w.stamp(stamp_ns);
        w.string(&f.parent);
        w.string(&f.child);
        for v in f.translation_m {
            w.f64(v);
        }
        for v in [0.0, 0.0, 0.0, 1.0] {
            w.f64(v);
        }
    }
    w.0
}

/// The URDF text of a log's `/robot_description` (a `foxglove.RobotDescription`).
pub fn urdf_of(log: &[u8]) -> Option<String> {
    let m = crate::reader::first_of(log, Topic::RobotDescription)?;
    let v: serde_json::Value = serde_json::from_slice(&m.data).ok()?;
    let data = v.get("data")?.as_str()?;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(data)
        .ok()?;
    String::from_utf8(bytes).ok()
}

/// The run a bag carries as [`RUN_METADATA`], if it does and it parses.
pub fn bag_run(bag: &[u8]) -> Option<RunMsg> {
    let reader =
        mcap::read::LinearReader::new_with_options(bag, mcap::read::Options::IgnoreEndMagic.into())
            .ok()?;
    // Up to the first bad record: after one, the linear reader can yield errors for ever
    // (found by fuzzing: a damaged bag never returned).
    reader.map_while(Result::ok).find_map(|r| match r {
        mcap::records::Record::Metadata(m) if m.name == RUN_METADATA => m
            .metadata
            .get(RUN_KEY)
            .and_then(|j| serde_json::from_str(j).ok()),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    /// A damaged bag that fuzzing found: the linear reader yielded the same error for ever
    /// after its first bad record, and the search for the run's record never returned. It
    /// must end (bounded here by a generous wait; it takes microseconds).
    #[test]
    fn a_damaged_bag_is_read_up_to_the_damage_and_the_search_ends() {
        let bag: &'static [u8] =
            include_bytes!("../../../drivers/fuzz/seeds/ros2_read/damaged-never-returned.mcap");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send((
                super::bag_run(bag).is_some(),
                crate::reader::run_of(bag).is_some(),
            ));
        });
        let found = rx.recv_timeout(std::time::Duration::from_secs(60));
        assert_eq!(found, Ok((false, false)), "the search did not end");
    }
}

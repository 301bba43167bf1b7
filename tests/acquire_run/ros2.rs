//! `acquire export-ros2`: a run's streams as a ROS 2 bag, read by the official MCAP ROS 2
//! decoder, and read back by `calibrate` into the same calibration.

use super::{acquire, log, test_rmse};
use crate::common::stderr;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn ros2_check(bag: &Path) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/ros2_check.py");
    let out = Command::new(crate::common::python())
        .arg(script)
        .arg(bag)
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).expect("the checker prints JSON")
}

#[test]
fn a_run_exported_as_a_ros2_bag_reads_in_ros_tools_and_calibrates_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let (file, bag) = (
        dir.path().join("cell.mcap"),
        dir.path().join("cell.ros2.mcap"),
    );
    let out = acquire(&[
        "--sim",
        "--points",
        "60",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = acquire(&["export-ros2", file.to_str().unwrap(), bag.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));

    let py = ros2_check(&bag);
    assert_eq!(py["profile"], "ros2");
    let joints = &py["channels"]["/joint_states"];
    assert_eq!(joints["schema"], "sensor_msgs/msg/JointState");
    assert_eq!(joints["schema_encoding"], "ros2msg");
    assert_eq!(joints["message_encoding"], "cdr");
    assert_eq!(
        py["channels"]["/cable_length"]["schema"],
        "std_msgs/msg/Float64"
    );
    // The bag stands on its own: the URDF, the guessed frames, the run.
    assert!(
        py["robot_description_chars"].as_u64().unwrap() > 500,
        "{py}"
    );
    let frames = py["tf_static"].as_array().unwrap();
    let run = log(&file, false).run.unwrap();
    let anchor = frames
        .iter()
        .find(|f| f["child"] == "cable_anchor_guess")
        .unwrap();
    assert_eq!(anchor["parent"], "base_link");
    let expect_anchor: Vec<f64> = run.anchor_mm.unwrap().iter().map(|v| v / 1000.0).collect();
    assert_eq!(anchor["translation"], serde_json::json!(expect_anchor));
    assert_eq!(anchor["rotation"], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    let point = frames
        .iter()
        .find(|f| f["child"] == "cable_point_guess")
        .unwrap();
    assert_eq!(point["parent"], "flange");
    assert_eq!(py["metadata"], serde_json::json!(["cablecal.run"]));

    // Every EGM message and reading, with the log's own values in ROS units.
    let raw = log(&file, true);
    assert_eq!(
        py["counts"]["/joint_states"].as_u64(),
        raw.counts.get("/robot/egm").copied()
    );
    assert_eq!(
        py["counts"]["/cable_length"].as_u64(),
        raw.counts.get("/indicator/length").copied()
    );
    let first_egm = raw.raw.iter().find_map(|e| match e {
        cablecal_log::reader::RawEvent::Egm(m) => Some(m.joints_deg.clone()),
        _ => None,
    });
    let position: Vec<f64> = py["joint_state"]["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let expect: Vec<f64> = first_egm.unwrap().iter().map(|d| d.to_radians()).collect();
    assert_eq!(position, expect);
    assert_eq!(py["joint_state"]["name"][0], "joint_1");

    // calibrate finds the points in the bag and calibrates as well as from the log.
    let (from_log, _) = test_rmse(&[file.to_str().unwrap()]);
    let (from_bag, doc) = test_rmse(&[bag.to_str().unwrap()]);
    let points = doc["points"].as_u64().unwrap();
    assert!(
        (54..=60).contains(&points),
        "{points} points found in the bag"
    );
    assert!(
        from_bag < 0.015 && from_log < 0.015,
        "bag {from_bag} mm, log {from_log} mm"
    );

    // The round trip: the bag gives the log's session, guesses and pose groups, so its
    // "before" and "after" (every point, no split) are the log's. Not to the bit: the bag
    // has no step events, and its windows are found again from the joint stream alone.
    let whole = |input: &Path| {
        let out = crate::common::calibrate(&[input.to_str().unwrap(), "--split", "none", "--json"]);
        assert!(out.status.success(), "{}", stderr(&out));
        let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
        let r = &doc["results"][0];
        let f = |k: &str| r[k]["train"]["rmse"].as_f64().unwrap();
        (
            f("before"),
            f("after"),
            doc["selection"]["criterion"].clone(),
        )
    };
    let (log_before, log_after, log_criterion) = whole(&file);
    let (bag_before, bag_after, bag_criterion) = whole(&bag);
    assert!(
        (bag_before / log_before - 1.0).abs() < 0.03,
        "before: bag {bag_before}, log {log_before}"
    );
    assert!(
        bag_after < 2.0 * log_after && log_after < 2.0 * bag_after,
        "after: bag {bag_after}, log {log_after}"
    );
    let groups = |c: &Value| {
        c.as_str()
            .unwrap()
            .split(" groups")
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(groups(&bag_criterion), groups(&log_criterion));

    // The same bag with the joints listed in another order in every message (as
    // ros2_control's broadcaster may publish them) calibrates exactly the same.
    let shuffled = dir.path().join("shuffled.ros2.mcap");
    let order = [3, 5, 0, 4, 1, 2];
    rewrite_joint_states(&bag, &shuffled, |names, q| {
        (
            order.iter().map(|&i| names[i].clone()).collect(),
            order.iter().map(|&i| q[i]).collect(),
        )
    });
    let (from_shuffled, doc_shuffled) = test_rmse(&[shuffled.to_str().unwrap()]);
    assert_eq!(from_shuffled, from_bag);
    assert_eq!(doc_shuffled["points"], doc["points"]);
    // A bag without one of the robot file's joints is refused, naming file and joint.
    let renamed = dir.path().join("renamed.ros2.mcap");
    rewrite_joint_states(&bag, &renamed, |names, q| {
        let mut names = names.to_vec();
        names[4] = "wrist_tilt".into();
        (names, q.to_vec())
    });
    let out = crate::common::calibrate(&[renamed.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("renamed.ros2.mcap") && err.contains("joint_5"),
        "{err}"
    );

    // A cut-off log exports what came before the cut, and says so.
    let bytes = std::fs::read(&file).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let cut_bag = dir.path().join("cut.ros2.mcap");
    let out = acquire(&[
        "export-ros2",
        cut.to_str().unwrap(),
        cut_bag.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("the log ends early"),
        "{}",
        stderr(&out)
    );
    let partial = ros2_check(&cut_bag)["counts"]["/joint_states"]
        .as_u64()
        .unwrap();
    assert!(
        partial > 0 && partial < raw.counts["/robot/egm"],
        "{partial}"
    );

    // An existing output is never overwritten; a wrong topic is named.
    let out = acquire(&["export-ros2", file.to_str().unwrap(), bag.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let out = crate::common::calibrate(&[bag.to_str().unwrap(), "--length-topic", "/nothing"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("/nothing"), "{}", stderr(&out));
}

/// Copies the bag `from` to `to` with every JointState's names and positions replaced by
/// `edit(names, positions)`; metadata records, schemas, channels (with their metadata) and
/// times are kept.
fn rewrite_joint_states(
    from: &Path,
    to: &Path,
    edit: impl Fn(&[String], &[f64]) -> (Vec<String>, Vec<f64>),
) {
    use cablecal_log::ros2::{decode_joint_state, encode_joint_state};
    let bytes = std::fs::read(from).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(std::fs::File::create(to).unwrap()))
        .unwrap();
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let mcap::records::Record::Metadata(m) = record.unwrap() {
            w.write_metadata(&m).unwrap();
        }
    }
    let mut channels = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let schema = m.channel.schema.as_ref().unwrap();
            let s = w
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .unwrap();
            w.add_channel(
                s,
                &m.channel.topic,
                &m.channel.message_encoding,
                &m.channel.metadata,
            )
            .unwrap()
        });
        let data = match m.channel.topic.as_str() {
            "/joint_states" => {
                let js = decode_joint_state(&m.data).unwrap();
                let (names, q) = edit(&js.names, &js.positions);
                encode_joint_state(js.stamp_ns, &names, &q)
            }
            _ => m.data.to_vec(),
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

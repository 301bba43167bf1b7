//! The Foxglove side of `calibrate --report DIR`: its `scene.mcap` read by the official
//! MCAP library with every message validated against Foxglove's published JSON Schemas
//! (`tests/independent/mcap_check.py`), both arms' frame trees in it, and the shipped
//! layout `config/foxglove/layout.json` consistent with the topics and frames of the
//! scene and of the acquisition log.

use crate::common::{calibrate, d1, python, stderr};
use cablecal_log::records::Topic;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `calibrate args --report DIR`; the scene's path (in a directory kept alive by the guard).
fn scene_of(args: &[&str]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let out = calibrate(&[args, &["--report", report.to_str().unwrap(), "-q"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    (dir, report.join("scene.mcap"))
}

/// mcap_check.py's summary of `file`, after asserting it found no problem.
fn checked(file: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/mcap_check.py");
    let out = Command::new(python())
        .arg(script)
        .arg(file)
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["problems"], serde_json::json!([]), "{}", file.display());
    doc
}

/// Every frame named on `/tf` of `file`: (parents, children).
fn frames(file: &Path) -> (BTreeSet<String>, BTreeSet<String>) {
    let bytes = std::fs::read(file).unwrap();
    let (mut parents, mut children) = (BTreeSet::new(), BTreeSet::new());
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != "/tf" {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        for t in v["transforms"].as_array().unwrap() {
            parents.insert(t["parent_frame_id"].as_str().unwrap().to_string());
            children.insert(t["child_frame_id"].as_str().unwrap().to_string());
        }
    }
    (parents, children)
}

#[test]
fn a_cable_report_scene_validates_and_holds_both_arms_at_every_held_out_point() {
    let d1 = d1();
    let (_dir, scene) = scene_of(&[d1.to_str().unwrap(), "--split", "blocks"]);
    let doc = checked(&scene);
    for topic in ["/tf", "/scene", "/residual"] {
        assert_eq!(
            doc["counts"][topic], 120,
            "{topic}: every point is held out once"
        );
    }
    let (parents, children) = frames(&scene);
    assert!(parents.contains("base_link"));
    for frame in [
        "nominal/link_6",
        "calibrated/flange",
        "calibrated/point",
        "nominal/point",
    ] {
        assert!(children.contains(frame), "{frame} in {children:?}");
    }
}

#[test]
fn a_tracker_report_scene_validates() {
    let owned = crate::common::ur10_series_b();
    let args: Vec<&str> = owned.iter().map(String::as_str).collect();
    let (_dir, scene) = scene_of(&args);
    let doc = checked(&scene);
    assert!(doc["counts"]["/scene"].as_u64().unwrap() > 100);
}

/// The panels the mosaic of `node` places.
fn leaves(node: &serde_json::Value, out: &mut Vec<String>) {
    match node {
        serde_json::Value::String(id) => out.push(id.clone()),
        serde_json::Value::Object(split) => {
            assert!(["row", "column"].contains(&split["direction"].as_str().unwrap()));
            leaves(&split["first"], out);
            leaves(&split["second"], out);
        }
        other => panic!("a layout node that is neither a panel nor a split: {other}"),
    }
}

#[test]
fn the_shipped_layout_names_only_panels_topics_and_frames_that_exist() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/foxglove/layout.json");
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for key in [
        "configById",
        "globalVariables",
        "userNodes",
        "playbackConfig",
        "layout",
    ] {
        assert!(layout.get(key).is_some(), "{key}");
    }
    let configs = layout["configById"].as_object().unwrap();
    let mut placed = Vec::new();
    leaves(&layout["layout"], &mut placed);
    let placed: BTreeSet<&str> = placed.iter().map(String::as_str).collect();
    let configured: BTreeSet<&str> = configs.keys().map(String::as_str).collect();
    assert_eq!(placed, configured, "every panel placed once and configured");
    // The topics it names: the scene's and the acquisition log's.
    let d1 = d1();
    let (_dir, scene) = scene_of(&[d1.to_str().unwrap()]);
    let doc = checked(&scene);
    let mut topics: BTreeSet<String> = doc["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap().to_string())
        .collect();
    topics.extend(Topic::ALL.iter().map(|t| t.name().to_string()));
    let mut named = Vec::new();
    for (id, config) in configs {
        match id.split('!').next().unwrap() {
            "3D" => {
                named.extend(config["topics"].as_object().unwrap().keys().cloned());
                let follow = config["followTf"].as_str().unwrap();
                assert!(
                    frames(&scene).0.contains(follow),
                    "{follow} is the scene's root"
                );
                let urdf = cablecal_export::urdf::urdf(
                    &cablecal_model::robot::RobotFile::parse(
                        cablecal_model::robot::IRB120_NOMINAL,
                        "n",
                    )
                    .unwrap(),
                    "n",
                );
                assert!(
                    urdf.contains(&format!("<link name=\"{follow}\"")),
                    "{follow} is the log's URDF root"
                );
            }
            "Plot" => named.extend(config["paths"].as_array().unwrap().iter().map(|p| {
                p["value"]
                    .as_str()
                    .unwrap()
                    .split('.')
                    .next()
                    .unwrap()
                    .to_string()
            })),
            "RawMessages" => named.push(config["topicPath"].as_str().unwrap().to_string()),
            other => panic!("{other}: a panel the test does not know"),
        }
    }
    for topic in named {
        assert!(
            topics.contains(&topic),
            "{topic} is neither the scene's nor the log's"
        );
    }
}

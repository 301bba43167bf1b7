//! The live view: an independent client (Python `websockets`, the Foxglove WebSocket
//! subprotocol) receives `/joint_states`, `/tf` and `/progress` during a simulated run,
//! each valid against its channel's schema, and every message it got is in the log as it
//! was sent (same topic, log time and bytes): the view shows the log and does not change it.

use crate::common::{python, stderr};
use std::collections::HashSet;
use std::path::Path;
use std::process::{Command, Stdio};

fn free_tcp_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// (topic, log time, bytes) of every message of the log.
fn logged(path: &Path) -> HashSet<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect()
}

#[test]
fn a_foxglove_client_watches_the_run_live_and_the_log_is_what_it_saw() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_tcp_port();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let client = Command::new(python())
        .arg(repo.join("tests/independent/live_check.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .arg(repo.join("crates/log/schemas/foxglove"))
        .args(["3", "90", "/joint_states", "/tf", "/progress"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python runs");
    let log = dir.path().join("live.mcap");
    let run = Command::new(crate::common::bin("acquire"))
        .args(["--sim", "--points", "50", "--no-progress", "--live"])
        .arg(format!("127.0.0.1:{port}"))
        .arg("--output")
        .arg(&log)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let out = client.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for topic in ["/joint_states", "/tf", "/progress"] {
        let n = seen["topics"][topic].as_u64().unwrap();
        assert!(n >= 3, "{topic}: {n} messages received live");
    }
    let in_log = logged(&log);
    for m in seen["messages"].as_array().unwrap() {
        let key = (
            m["topic"].as_str().unwrap().to_string(),
            m["log_ns"].as_u64().unwrap(),
            m["payload"].as_str().unwrap().as_bytes().to_vec(),
        );
        assert!(
            in_log.contains(&key),
            "{} at {}: not in the log as sent",
            key.0,
            key.1
        );
    }
    let points = in_log.iter().filter(|m| m.0 == "/sync/point").count();
    assert_eq!(points, 50, "the run stored every point");
}

#[test]
fn a_live_address_that_cannot_be_listened_on_is_bad_input() {
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = busy.local_addr().unwrap();
    let out = Command::new(crate::common::bin("acquire"))
        .args(["--sim", "--points", "5", "--live", &addr.to_string()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--live"), "{}", stderr(&out));
}

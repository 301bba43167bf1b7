//! The robot drivers against independent implementations: abb_robot_client (PyPI, a widely
//! used PC-side EGM/RWS client) reads joints from the simulated controller over EGM and RWS
//! 1.0, and a robot-side sender built on that library's protobuf messages feeds the
//! project's EGM receiver. Python and the package are installed by the README's test
//! command (`tests/independent/requirements.txt`).

use crate::common::{free_udp_port, start_sim_robot, stderr};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

fn script() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/abb_robot_client_check.py")
}

#[test]
fn abb_robot_client_reads_the_simulator_over_egm_and_rws() {
    let egm = free_udp_port();
    let (_sim, rws) = start_sim_robot(egm);
    let out = Command::new(crate::common::python())
        .arg(script())
        .args(["client", &egm.to_string(), &rws])
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("ok egm 50"));
}

#[test]
fn the_egm_receiver_reads_an_independent_robot_side_sender() {
    let port = free_udp_port();
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(
        &cfg,
        format!("[robot]\negm_bind = \"127.0.0.1:{port}\"\ncontroller = \"127.0.0.1\"\n"),
    )
    .unwrap();
    let reader = Command::new(env!("CARGO_BIN_EXE_acquire"))
        .args([
            "robot",
            "--config",
            cfg.to_str().unwrap(),
            "--count",
            "40",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("acquire robot starts");
    // Wait until acquire has bound the port (binding it here then fails).
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok() {
        assert!(
            std::time::Instant::now() < deadline,
            "acquire robot never listened"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let sender = Command::new(crate::common::python())
        .arg(script())
        .args(["robot", &port.to_string(), "40"])
        .output()
        .expect("python3 runs");
    assert!(sender.status.success(), "{}", stderr(&sender));
    let out = reader.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 40);
    for (k, l) in lines.iter().enumerate() {
        let seq = (k + 1) as u64;
        assert_eq!(l["seq"], seq);
        let q = l["joints_deg"].as_array().unwrap();
        assert_eq!(q[0].as_f64().unwrap(), 0.5 * seq as f64);
        assert_eq!(q[5].as_f64().unwrap(), 90.0);
        assert_eq!(
            l["robot_time_s"].as_f64().unwrap(),
            1_700_000_000.0 + seq as f64 + 0.25
        );
    }
}

//! RWS 2.0 end to end: `acquire robot` reads the joint target from `acquire sim-robot
//! --rws-version 2` over HTTPS with the pinned certificate, and a simulated cell whose
//! controller speaks RWS 2.0 runs the measurement plan; configuration mistakes are named.

use crate::common::{Killed, free_udp_port, stderr};
use cablecal_daemon::acquire::config::{AcquireFile, SIM};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn acquire_robot_reads_the_joint_target_over_https_with_the_pinned_certificate() {
    let dir = tempfile::tempdir().unwrap();
    let cert = dir.path().join("controller.pem");
    let egm = free_udp_port();
    let mut child = Command::new(crate::common::bin("acquire"))
        .args([
            "sim-robot",
            "--egm-target",
            &format!("127.0.0.1:{egm}"),
            "--rws-version",
            "2",
        ])
        .arg("--rws-cert")
        .arg(&cert)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let _sim = Killed(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let url = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(10))
            .expect("sim-robot prints its URL");
        if let Some(rest) = line.strip_prefix("RWS 2.0: ") {
            break rest.split_whitespace().next().unwrap().to_string();
        }
    };
    assert!(url.starts_with("https://127.0.0.1:"), "{url}");
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(
        &cfg,
        format!(
            "[robot]\negm_bind = \"127.0.0.1:{egm}\"\ncontroller = \"127.0.0.1\"\nrws_url = \"{url}\"\nrws_version = 2\nrws_ca_file = \"{}\"\nrws_password_env = \"RWS2_TEST_PASSWORD\"\n",
            cert.display()
        ),
    )
    .unwrap();
    let out = Command::new(crate::common::bin("acquire"))
        .args(["robot", "--config", cfg.to_str().unwrap(), "--count", "25"])
        .env("RWS2_TEST_PASSWORD", "robotics")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("RWS joint target: ["), "{text}");
    assert!(!text.contains("robotics") && !stderr(&out).contains("robotics"));
}

#[test]
fn a_simulated_cell_with_an_rws_2_controller_runs_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("sim2.toml");
    std::fs::write(
        &cfg,
        SIM.replace("rws_version = 1\nseed", "rws_version = 2\nseed"),
    )
    .unwrap();
    let file = dir.path().join("cell2.mcap");
    let out = Command::new(crate::common::bin("acquire"))
        .args([
            "--sim",
            "--config",
            cfg.to_str().unwrap(),
            "--points",
            "30",
            "--output",
        ])
        .arg(&file)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let bytes = std::fs::read(&file).unwrap();
    let log = cablecal_log::reader::read_log(&bytes, false).unwrap();
    assert_eq!(log.points.len(), 30);
    let d = serde_json::to_value(log.diagnostics.unwrap()).unwrap();
    assert_eq!(d["rws"]["handshakes"], 1, "{d}");
    assert!(
        d["rws"]["requests"].as_u64().unwrap() > 30 * 6,
        "mastership around writes: {d}"
    );
}

#[test]
fn rws_2_configuration_mistakes_name_the_key() {
    let check = |robot: &str, key: &str| {
        let text = format!("[robot]\ncontroller = \"10.0.0.1\"\n{robot}");
        let e = AcquireFile::parse(&text, "r.toml")
            .unwrap()
            .robot("r.toml")
            .unwrap_err();
        assert!(e.to_string().contains(key), "{e}");
    };
    check(
        "rws_url = \"http://10.0.0.1\"\nrws_version = 2\n",
        "rws_url",
    );
    check(
        "rws_url = \"https://10.0.0.1\"\nrws_version = 2\n",
        "rws_ca_file",
    );
    let ok = "[robot]\ncontroller = \"10.0.0.1\"\nrws_url = \"https://10.0.0.1\"\nrws_version = 2\nrws_accept_invalid_certs = true\n";
    AcquireFile::parse(ok, "r.toml")
        .unwrap()
        .robot("r.toml")
        .unwrap();
}

//! Bad configuration and missing devices get their own exit codes; the systemd unit runs
//! the daemon with flags it accepts.

use super::acquire;
use crate::common::{exposure_score, stderr};
use cablecal_daemon::acquire::config::SIM;
use std::path::Path;
use std::process::Command;

#[test]
fn bad_configuration_and_missing_devices_have_their_own_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[acquire]\nwindow_mss = 3\n").unwrap();
    let out = acquire(&["--config", bad.to_str().unwrap(), "--points", "5"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("window_mss") && stderr(&out).contains("bad.toml"));

    let out = acquire(&["--sim"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--points"), "{}", stderr(&out));

    let out = acquire(&["--sim", "--points", "0"]);
    assert_eq!(out.status.code(), Some(2));

    // The point count may come from the configuration (what the unit relies on); a count
    // out of range there is named by its key.
    let zero = dir.path().join("zero.toml");
    std::fs::write(&zero, SIM.replace("[plan]", "[plan]\npoints = 0")).unwrap();
    let out = acquire(&["--sim", "--config", zero.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("[plan] points"), "{}", stderr(&out));

    // A device that is not there: exit 4, naming it.
    let missing = dir.path().join("missing.toml");
    let text = SIM
        .replace(
            "port = \"simulated\"",
            "port = \"/dev/serial/by-id/no-such-adapter\"",
        )
        .replace(
            "rws_user = \"Default User\"",
            "rws_user = \"Default User\"\nrws_password_env = \"ACQUIRE_TEST_PASSWORD\"",
        );
    std::fs::write(&missing, text).unwrap();
    let out = Command::new(crate::common::bin("acquire"))
        .args([
            "--config",
            missing.to_str().unwrap(),
            "--points",
            "5",
            "--output",
        ])
        .arg(dir.path().join("x.mcap"))
        .env("ACQUIRE_TEST_PASSWORD", "robotics")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4), "{}", stderr(&out));
    assert!(stderr(&out).contains("no-such-adapter"), "{}", stderr(&out));
}

#[test]
fn the_systemd_unit_runs_the_daemon_as_a_notify_service_with_flags_it_accepts() {
    let unit = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config/acquire.service"),
    )
    .unwrap();
    for line in [
        "Type=notify",
        "Restart=on-failure",
        "RestartPreventExitStatus=2 3",
        "SupplementaryGroups=dialout",
        "StateDirectory=acquire",
        "User=acquire",
    ] {
        assert!(unit.lines().any(|l| l == line), "{line} missing");
    }
    assert!(unit.lines().any(|l| l.starts_with("WatchdogSec=")));
    let exec = unit
        .lines()
        .find_map(|l| l.strip_prefix("ExecStart=/usr/bin/acquire "))
        .unwrap();
    // The point count is the configuration's ([plan] points), not the unit's.
    assert!(!exec.contains("--points"), "{exec}");
    // The unit's flags parse; only the configuration file is missing here (exit 2).
    let args: Vec<String> = exec
        .split_whitespace()
        .map(|a| a.replace("/etc/acquire/acquire.toml", "/nonexistent/acquire.toml"))
        .collect();
    let out = Command::new(crate::common::bin("acquire"))
        .args(&args)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("/nonexistent/acquire.toml"),
        "{}",
        stderr(&out)
    );
}

/// `systemd-analyze security` rates the unit at most 2.0 ("OK"); skipped only where the
/// tool (or its offline mode, systemd 250 and later) is missing.
#[test]
fn the_systemd_unit_is_locked_down() {
    let unit = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/acquire.service");
    let Ok(out) = Command::new("systemd-analyze")
        .args(["security", "--offline=true", "--no-pager"])
        .arg(&unit)
        .output()
    else {
        eprintln!("systemd-analyze not found: skipped");
        return;
    };
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    if !text.contains("Overall exposure level") {
        eprintln!(
            "systemd-analyze has no offline security check: skipped ({})",
            stderr(&out)
        );
        return;
    }
    let score = exposure_score(&text).unwrap_or_else(|| panic!("unreadable score: {text}"));
    assert!(score <= 2.0, "{text}");
    let unit = std::fs::read_to_string(&unit).unwrap();
    assert!(
        unit.lines().any(|l| l == "DeviceAllow=char-ttyACM rw"),
        "CDC-ACM adapters"
    );
}

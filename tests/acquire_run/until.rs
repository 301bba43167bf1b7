//! A run that stops when it is accurate enough (`--until-sigma`) or has cost enough robot
//! time (`--max-cell-minutes`), says why in its summary and its log, and refuses targets and
//! settings that make no sense before anything moves.

use super::{acquire, log};
use crate::common::stderr;

/// The `/progress` messages of a log, as JSON.
fn progress(path: &std::path::Path) -> Vec<serde_json::Value> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/progress")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect()
}

#[test]
fn a_run_stops_at_its_sigma_target_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("until.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "400",
        "--until-sigma",
        "0.006",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("stopped: the predicted position sigma"),
        "{}",
        stderr(&out)
    );
    let contents = log(&file, false);
    let n = contents.points.len();
    // Five points per identified parameter at least (about 27 of them here).
    assert!((100..400).contains(&n), "{n} points");
    let d = contents.diagnostics.unwrap();
    assert!(
        d.stop_reason
            .unwrap()
            .contains("reached the target 0.006 mm")
    );
    assert!(d.predicted_sigma_mm.unwrap() <= 0.006);
    // The sigma and the robot time to the target went out on /progress as the run went.
    let p = progress(&file);
    assert!(
        p.iter().any(|m| m["predicted_sigma_mm"].as_f64().is_some()
            && m["time_to_target_s"].as_f64().is_some()
            && m["sigma_target_mm"] == 0.006),
        "{p:?}"
    );
}

#[test]
fn a_run_stops_at_its_robot_time_bound() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bound.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "400",
        "--max-cell-minutes",
        "2",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let contents = log(&file, false);
    let d = contents.diagnostics.unwrap();
    assert!(
        d.stop_reason
            .unwrap()
            .contains("reached the bound of 2.0 min")
    );
    let spent = d.cell_time.unwrap().total_s;
    // It stops at the first point past the bound: one pose (a few seconds) beyond it.
    assert!((120.0..140.0).contains(&spent), "{spent} s");
    assert!(contents.points.len() < 400);
}

#[test]
fn senseless_targets_and_plan_settings_are_refused_before_anything_moves() {
    for bad in ["0", "-1", "nan", "inf", "abc"] {
        let flag = format!("--until-sigma={bad}");
        let out = acquire(&["--sim", "--points", "50", &flag]);
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", stderr(&out));
        assert!(stderr(&out).contains("above zero"), "{}", stderr(&out));
    }
    let out = acquire(&["--sim", "--points", "5", "--max-cell-minutes=-3"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    // A target the plan's own prediction cannot reach: said at the start, with its best.
    let out = acquire(&["--sim", "--points", "50", "--until-sigma", "0.00001"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("at best") && stderr(&out).contains("50 poses"),
        "{}",
        stderr(&out)
    );
    let dir = tempfile::tempdir().unwrap();
    let sim = cablecal_daemon::acquire::config::SIM;
    for (key, value, named) in [
        ("design", "\"random\"", "[plan] design"),
        ("until_sigma_mm", "-0.1", "[plan] until_sigma_mm"),
        ("candidates", "5", "[plan] candidates"),
        ("joint_accel_deg_s2", "[]", "[plan] joint_accel_deg_s2"),
    ] {
        let config = dir.path().join(format!("{key}.toml"));
        std::fs::write(
            &config,
            sim.replace("[plan]", &format!("[plan]\n{key} = {value}")),
        )
        .unwrap();
        let out = acquire(&[
            "plan",
            "--sim",
            "-c",
            config.to_str().unwrap(),
            "--points",
            "5",
            "--export",
            "x.csv",
        ]);
        assert_eq!(out.status.code(), Some(2), "{key}: {}", stderr(&out));
        assert!(stderr(&out).contains(named), "{key}: {}", stderr(&out));
    }
}

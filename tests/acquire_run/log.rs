//! A simulated run read by `calibrate` (stored and re-derived points) and by the official
//! MCAP Python library.

use super::{acquire, log, python_check, test_rmse};
use crate::common::stderr;

#[test]
fn a_simulated_run_is_read_by_calibrate_and_by_an_independent_mcap_reader() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cell.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "120",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(file.exists() && !dir.path().join("cell.mcap.active").exists());
    // One JSON line per stored point on standard output (not a terminal).
    let lines = String::from_utf8_lossy(&out.stdout);
    let stored = lines
        .lines()
        .filter(|l| l.contains("\"event\":\"point\""))
        .count();
    assert_eq!(stored, 120);

    let py = python_check(&[file.to_str().unwrap()]);
    assert_eq!(py["problems"].as_array().unwrap().len(), 0, "{py}");
    assert_eq!(py["counts"]["/sync/point"], 120, "{py}");
    let channels: Vec<&str> = py["channels"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    for topic in [
        "/run",
        "/robot/egm",
        "/indicator/length",
        "/robot/step",
        "/sync/point",
        "/diagnostics",
        "/robot/clock",
        "/progress",
    ] {
        assert!(channels.contains(&topic), "{topic} missing: {py}");
        assert!(
            py["counts"][topic].as_u64().unwrap_or(0) > 0,
            "{topic} empty: {py}"
        );
    }
    assert_eq!(py["schemas"].as_array().unwrap().len(), channels.len());
    for m in ["robot_model", "run", "session", "simulation"] {
        assert!(
            py["metadata"].as_array().unwrap().iter().any(|v| v == m),
            "{py}"
        );
    }
    // The configuration as written and the nominal robot as URDF (sorted by name).
    assert_eq!(py["attachments"][0], "robot.urdf", "{py}");
    assert_eq!(py["attachments"][1], "sim.toml", "{py}");
    let total: u64 = py["counts"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(py["statistics_messages"].as_u64().unwrap(), total);

    // Foxglove's channels: the published schemas, every message valid against them (the
    // checker's count of problems above), the robot, the plan and the moving robot.
    for topic in ["/joint_states", "/tf", "/scene", "/robot_description"] {
        assert!(
            py["counts"][topic].as_u64().unwrap_or(0) > 0,
            "{topic} empty: {py}"
        );
    }
    for schema in [
        "foxglove.JointStates",
        "foxglove.FrameTransforms",
        "foxglove.SceneUpdate",
        "foxglove.Log",
        "foxglove.RobotDescription",
    ] {
        assert!(
            py["schemas"]
                .as_array()
                .unwrap()
                .iter()
                .any(|s| s == schema),
            "{schema}: {py}"
        );
    }

    // Full-precision joints, and the calibration recovers the simulated robot to within
    // 1.5x the sensor noise (0.01 mm).
    let contents = log(&file, false);
    invalid_foxglove_messages_are_caught(dir.path(), contents.run.as_ref().unwrap());
    assert_eq!(contents.points.len(), 120);
    assert!(
        contents
            .points
            .iter()
            .any(|p| p.measured.joints_deg[0].fract() != 0.0)
    );
    let (rmse, doc) = test_rmse(&[file.to_str().unwrap()]);
    assert!(rmse < 0.015, "test RMSE {rmse} mm");
    assert_eq!(doc["points"], 120);
    // Re-derived from the raw streams by the same window logic.
    let (rmse, doc) = test_rmse(&[file.to_str().unwrap(), "--rederive"]);
    assert!(rmse < 0.015, "re-derived test RMSE {rmse} mm");
    assert!(doc["points"].as_u64().unwrap() >= 114, "{}", doc["points"]);
    the_robot_time_is_the_simulated_cells(&file, &stderr(&out));
    the_hidden_truth_measures_the_calibration(&file);
}

/// The run's robot time, on the simulated controller's clock (80 times the host's in
/// `config/sim.toml`): in the summary, on `/progress` and in the last `/diagnostics`, its
/// parts adding up to the host span from the first command to the last point times 80.
fn the_robot_time_is_the_simulated_cells(file: &std::path::Path, stderr: &str) {
    assert!(
        stderr.contains("robot time") && stderr.contains("on the controller clock"),
        "{stderr}"
    );
    let contents = log(file, true);
    let diagnostics = contents.diagnostics.clone().unwrap();
    assert_eq!(diagnostics.stop_reason.as_deref(), Some("the plan is done"));
    let cell = diagnostics.cell_time.expect("cell time");
    let parts = cell.moving_s + cell.settling_s + cell.measuring_s + cell.remeasuring_s;
    assert!((parts - cell.total_s).abs() < 1e-6, "{cell:?}");
    assert!(cell.moving_s > 0.0 && cell.settling_s > 0.0 && cell.measuring_s > 0.0);
    let first_command = contents
        .raw
        .iter()
        .find_map(|e| match e {
            cablecal_log::reader::RawEvent::Step(s) => Some(s.t_mono_ns),
            _ => None,
        })
        .unwrap();
    let last_end = contents.points.last().unwrap().measured.end_mono_ns;
    let host_s = (last_end - first_command) as f64 / 1e9;
    let ratio = cell.total_s / (80.0 * host_s);
    assert!(
        (ratio - 1.0).abs() < 0.05,
        "{cell:?} against {host_s} s of host time"
    );
    assert_eq!(cell.clock, "controller");
    // Every window measured is 40 ms of the host's, 3.2 s of the cell's.
    let windows = 3.2 * contents.points.len() as f64;
    assert!((cell.measuring_s / windows - 1.0).abs() < 0.05, "{cell:?}");
}

/// `calibrate` reports the true position error of a simulated log's calibration (never
/// fitting it) and of the nominal robot.
fn the_hidden_truth_measures_the_calibration(file: &std::path::Path) {
    let (_, doc) = test_rmse(&[file.to_str().unwrap()]);
    let truth = &doc["results"][0]["truth"];
    let (after, before) = (
        truth["position_rmse_mm"].as_f64().unwrap(),
        truth["nominal_position_rmse_mm"].as_f64().unwrap(),
    );
    assert_eq!(truth["poses"], 1000, "{truth}");
    assert!(after < 0.02 && before > 100.0 * after, "{truth}");
    assert!(truth["position_max_mm"].as_f64().unwrap() >= after);
}

/// 250 random single-byte mutations of a simulated log: `calibrate` reads what is sound
/// (exit 0) or refuses the file (exit 2), and never crashes (101) or aborts (134).
#[test]
fn damaged_logs_are_read_up_to_the_damage_or_refused_never_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cell.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "30",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let bytes = std::fs::read(&file).unwrap();
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let damaged = dir.path().join("damaged.mcap");
    let mut codes = std::collections::BTreeMap::new();
    for k in 0..250 {
        let mut b = bytes.clone();
        let at = (next() % b.len() as u64) as usize;
        b[at] ^= 1 << (next() % 8);
        std::fs::write(&damaged, &b).unwrap();
        let path = damaged.to_str().unwrap();
        let mut args = vec![path, "--method", "lm", "--prior", "50,5", "--model", "dh"];
        args.extend(["--split", "none"]);
        if k % 5 == 0 {
            args.push("--rederive");
        }
        let out = crate::common::calibrate(&args);
        let code = out.status.code();
        assert!(
            matches!(code, Some(0) | Some(2)),
            "byte {at}: exit {code:?}: {}",
            stderr(&out)
        );
        *codes.entry(code).or_insert(0) += 1;
    }
    assert!(codes.contains_key(&Some(0)), "{codes:?}");
}

/// The independent check is not a formality: a log whose Foxglove messages break the
/// published schemas is reported.
fn invalid_foxglove_messages_are_caught(
    dir: &std::path::Path,
    run: &cablecal_log::records::RunMsg,
) {
    use cablecal_log::records::Topic;
    let path = dir.join("broken.mcap");
    let mut w = crate::common::log_writer(&path, run);
    let no_level = serde_json::json!({"timestamp": {"sec": 1, "nsec": 0}, "message": "m", "name": "n", "file": "", "line": 0});
    w.write(Topic::Log, 1, 1, &no_level).unwrap();
    let text_position = serde_json::json!({"timestamp": {"sec": 1, "nsec": 0}, "joints": [{"name": "joint_1", "position": "0.5"}]});
    w.write(Topic::JointStates, 2, 2, &text_position).unwrap();
    w.finish().unwrap();
    let py = python_check(&[path.to_str().unwrap()]);
    let problems: Vec<&str> = py["problems"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p.as_str())
        .collect();
    assert!(
        problems
            .iter()
            .any(|p| p.starts_with("/log: 'level' is a required property")),
        "{problems:?}"
    );
    assert!(
        problems
            .iter()
            .any(|p| p.starts_with("/joint_states: '0.5' is not of type 'number'")),
        "{problems:?}"
    );
}

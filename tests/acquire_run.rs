//! The acquisition daemon end to end on the simulated cell: a run's log read by
//! `calibrate` and by the official MCAP Python library, a SIGKILL mid-run and `--resume`,
//! faults injected during a run, and bad configuration or missing devices.

use crate::common::{Killed, calibrate, stderr};
use cablecal::acquire::config::SIM;
use cablecal::input::mcap_log::{LogContents, RawEvent, read_log};
use serde_json::Value;
use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

fn acquire(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_acquire"))
        .args(args)
        .output()
        .expect("acquire runs")
}

fn python_check(args: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/mcap_check.py");
    let out = Command::new("python3")
        .arg(script)
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).expect("the checker prints JSON")
}

fn log(path: &Path, raw: bool) -> LogContents {
    let bytes = std::fs::read(path).unwrap();
    read_log(&bytes, &path.display().to_string(), raw).unwrap()
}

fn test_rmse(inputs: &[&str]) -> (f64, Value) {
    let mut args = inputs.to_vec();
    args.push("--json");
    let out = calibrate(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rmse = doc["results"][0]["after"]["test"]["rmse"].as_f64().unwrap();
    (rmse, doc)
}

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
    assert_eq!(py["attachments"][0], "sim.toml");
    let total: u64 = py["counts"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(py["statistics_messages"].as_u64().unwrap(), total);

    // Full-precision joints, and the calibration recovers the simulated robot to within
    // 1.5x the sensor noise (0.01 mm).
    let contents = log(&file, false);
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
}

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

#[test]
fn sigkill_loses_at_most_the_last_second_and_resume_completes_the_plan_once() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("run.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_acquire"))
        .args([
            "--sim",
            "--points",
            "150",
            "--output",
            first.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut child = Killed(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    // Kill at a random moment 2 to 5 s after the first point.
    let mut reported: Vec<(u64, u64)> = Vec::new();
    let mut started = None;
    let delay = Duration::from_millis(2000 + wall_ns() % 3000);
    let deadline = Instant::now() + Duration::from_secs(60);
    while started.is_none_or(|s: Instant| s.elapsed() < delay) {
        assert!(Instant::now() < deadline, "no points from the run");
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(20)) {
            let v: Value = serde_json::from_str(&line).unwrap();
            if v["event"] == "point" {
                started.get_or_insert_with(Instant::now);
                reported.push((
                    v["index"].as_u64().unwrap(),
                    v["t_wall_ns"].as_u64().unwrap(),
                ));
            }
        }
    }
    child.0.kill().unwrap(); // SIGKILL
    let killed_at = wall_ns();
    child.0.wait().unwrap();
    while let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) {
        let v: Value = serde_json::from_str(&line).unwrap();
        if v["event"] == "point" {
            reported.push((
                v["index"].as_u64().unwrap(),
                v["t_wall_ns"].as_u64().unwrap(),
            ));
        }
    }
    let active = dir.path().join("run.mcap.active");
    assert!(active.exists() && !first.exists());
    let cut = log(&active, false);
    let kept: BTreeSet<u64> = cut.points.iter().map(|p| p.index as u64).collect();
    let old_enough: Vec<u64> = reported
        .iter()
        .filter(|(_, t)| *t + 1_000_000_000 < killed_at)
        .map(|(i, _)| *i)
        .collect();
    assert!(!old_enough.is_empty());
    for i in &old_enough {
        assert!(
            kept.contains(i),
            "point {i}, stored over 1 s before the kill, is lost"
        );
    }
    // The official reader agrees on the cut-off file.
    let py = python_check(&["--linear", active.to_str().unwrap()]);
    assert_eq!(
        py["counts"]["/sync/point"].as_u64().unwrap(),
        kept.len() as u64,
        "{py}"
    );

    let second = dir.path().join("resumed.mcap");
    let out = acquire(&[
        "--sim",
        "--resume",
        active.to_str().unwrap(),
        "--output",
        second.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let rest = log(&second, false);
    assert_eq!(
        rest.run.as_ref().unwrap().session,
        cut.run.as_ref().unwrap().session
    );
    let mut poses: Vec<usize> = cut
        .points
        .iter()
        .chain(&rest.points)
        .map(|p| p.pose_index)
        .collect();
    poses.sort_unstable();
    assert_eq!(
        poses,
        (0..150).collect::<Vec<_>>(),
        "every pose stored exactly once"
    );
    // Both files together: one session.
    let (rmse, doc) = test_rmse(&[active.to_str().unwrap(), second.to_str().unwrap()]);
    assert_eq!(doc["points"], 150);
    let offsets = doc["results"][0]["parameters"]["offsets_mm"]
        .as_object()
        .unwrap();
    assert_eq!(
        offsets.len(),
        1,
        "one session across both files: {offsets:?}"
    );
    assert!(offsets.contains_key(&cut.run.as_ref().unwrap().session));
    assert!(rmse < 0.015, "{rmse}");
}

fn sim_config(dir: &Path, sim_overrides: &[(&str, &str)]) -> PathBuf {
    let mut text = SIM.to_string();
    for (key, value) in sim_overrides {
        let start = text
            .find(&format!("\n{key} = "))
            .unwrap_or_else(|| panic!("{key}"))
            + 1;
        let end = start + text[start..].find('\n').unwrap();
        text.replace_range(start..end, &format!("{key} = {value}"));
    }
    let path = dir.join("faulty.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn injected_faults_never_reach_a_stored_point() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = sim_config(
        dir.path(),
        &[
            ("indicator_vanish_at_s", "[1.5]"),
            ("indicator_vanish_for_s", "5"),
            ("egm_loss", "0.05"),
            ("rws_busy_every_s", "1.0"),
        ],
    );
    let file = dir.path().join("faults.mcap");
    let out = acquire(&[
        "--sim",
        "--config",
        cfg.to_str().unwrap(),
        "--points",
        "80",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let l = log(&file, true);
    assert_eq!(l.points.len(), 80);
    let faults: Vec<(u64, u64)> = l
        .raw
        .iter()
        .filter_map(|e| match e {
            RawEvent::Fault(f) => Some((f.from_mono_ns, f.to_mono_ns)),
            _ => None,
        })
        .collect();
    assert!(
        faults.len() > 5,
        "the port vanished: {} faults",
        faults.len()
    );
    let egm: Vec<(u64, u32, bool)> = l
        .raw
        .iter()
        .filter_map(|e| match e {
            RawEvent::Egm(m) => Some((m.t_mono_ns, m.seq, m.gap_before)),
            _ => None,
        })
        .collect();
    assert!(
        egm.iter().filter(|e| e.2).count() > 10,
        "EGM loss shows as gaps"
    );
    for p in &l.points {
        let m = &p.measured;
        assert!(
            !faults
                .iter()
                .any(|(a, b)| *a <= m.end_mono_ns && *b >= m.start_mono_ns),
            "point {} overlaps an indicator fault",
            p.index
        );
        let inside: Vec<&(u64, u32, bool)> = egm
            .iter()
            .filter(|e| e.0 >= m.start_mono_ns && e.0 <= m.end_mono_ns)
            .collect();
        assert_eq!(inside.len(), m.egm_samples);
        assert!(
            inside.iter().skip(1).all(|e| !e.2),
            "point {} has an EGM gap",
            p.index
        );
        assert_eq!(
            (m.last_seq - m.first_seq + 1) as usize,
            m.egm_samples,
            "point {}",
            p.index
        );
    }
    // Every fault was met, counted and survived.
    let d = l.diagnostics.as_ref().expect("diagnostics");
    assert!(d["indicator"]["port_lost"].as_u64().unwrap() > 0, "{d}");
    assert!(d["indicator"]["reopens"].as_u64().unwrap() >= 1, "{d}");
    assert!(d["egm"]["lost"].as_u64().unwrap() > 0, "{d}");
    assert!(d["rws"]["busy_backoffs"].as_u64().unwrap() > 0, "{d}");
    assert!(d["remeasured"].as_u64().unwrap() > 0, "{d}");
    let (rmse, _) = test_rmse(&[file.to_str().unwrap()]);
    assert!(rmse < 0.015, "{rmse}");
}

#[test]
fn a_pose_file_run_split_by_duration_gives_self_describing_files_of_one_session() {
    let dir = tempfile::tempdir().unwrap();
    let poses = dir.path().join("poses.csv");
    let mut text = String::from("q1,q2,q3,q4,q5,q6\n");
    for k in 0..40 {
        let k = k as f64;
        text.push_str(&format!(
            "{},{},{},{},{},{}\n",
            -60.0 + 3.0 * k,
            -20.0 + k,
            10.0 - 0.5 * k,
            -30.0 + 1.5 * k,
            40.0 + 0.5 * k,
            20.0 - k
        ));
    }
    std::fs::write(&poses, text).unwrap();
    let cfg = sim_config(dir.path(), &[("split_duration_s", "0.8")]);
    let first = dir.path().join("split.mcap");
    let out = acquire(&[
        "--sim",
        "--config",
        cfg.to_str().unwrap(),
        "--poses",
        poses.to_str().unwrap(),
        "--points",
        "40",
        "--output",
        first.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut files = vec![first.clone()];
    for i in 1.. {
        let f = dir.path().join(format!("split-{i:03}.mcap"));
        if !f.exists() {
            break;
        }
        files.push(f);
    }
    assert!(files.len() >= 2, "split by duration: {files:?}");
    let mut poses_seen = Vec::new();
    let mut sessions = BTreeSet::new();
    for (i, f) in files.iter().enumerate() {
        let l = log(f, false);
        let run = l.run.as_ref().unwrap();
        assert_eq!(run.file_index as usize, i);
        assert_eq!(run.poses_deg.len(), 40);
        assert_eq!(run.poses_deg[7][0], -60.0 + 21.0);
        sessions.insert(run.session.clone());
        poses_seen.extend(l.points.iter().map(|p| p.pose_index));
        let py = python_check(&[f.to_str().unwrap()]);
        assert!(py["metadata"].as_array().unwrap().len() >= 3, "{py}");
        assert_eq!(py["problems"].as_array().unwrap().len(), 0, "{py}");
    }
    assert_eq!(sessions.len(), 1);
    assert_eq!(poses_seen, (0..40).collect::<Vec<_>>());
}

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
    let out = Command::new(env!("CARGO_BIN_EXE_acquire"))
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
    // The unit's flags parse; only the configuration file is missing here (exit 2).
    let args: Vec<String> = exec
        .split_whitespace()
        .map(|a| a.replace("/etc/acquire/acquire.toml", "/nonexistent/acquire.toml"))
        .collect();
    let out = Command::new(env!("CARGO_BIN_EXE_acquire"))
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

#[test]
fn sigterm_finishes_the_file_and_systemd_hears_ready_status_watchdog_and_stopping() {
    use std::os::unix::net::UnixDatagram;
    let dir = tempfile::tempdir().unwrap();
    let sock_path = dir.path().join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let file = dir.path().join("term.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_acquire"))
        .args([
            "--sim",
            "--points",
            "1000",
            "--output",
            file.to_str().unwrap(),
        ])
        .env("NOTIFY_SOCKET", &sock_path)
        .env("WATCHDOG_USEC", "20000000")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let pid = child.id();
    let mut child = Killed(child);
    let mut lines = BufReader::new(stdout).lines();
    // Let a few points and two progress reports pass, then stop as systemd does.
    let mut progress = 0;
    let deadline = Instant::now() + Duration::from_secs(60);
    while progress < 2 {
        assert!(Instant::now() < deadline);
        let line = lines.next().expect("the run goes on").unwrap();
        if line.contains("\"event\":\"progress\"") {
            progress += 1;
        }
    }
    let kill = Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.0.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.0.stderr.take().unwrap(), &mut err).unwrap();
    assert!(err.contains("stopped before the end of the plan"), "{err}");
    // The file was finished: renamed, with a summary the official reader accepts.
    assert!(file.exists() && !dir.path().join("term.mcap.active").exists());
    let py = python_check(&[file.to_str().unwrap()]);
    let points = py["counts"]["/sync/point"].as_u64().unwrap();
    assert!(points > 5 && points < 1000, "{points}");
    let mut heard = Vec::new();
    let mut buf = [0u8; 4096];
    while let Ok(n) = sock.recv(&mut buf) {
        heard.push(String::from_utf8_lossy(&buf[..n]).into_owned());
    }
    let all = heard.join("\n");
    for state in ["READY=1", "STATUS=", "WATCHDOG=1", "STOPPING=1"] {
        assert!(all.contains(state), "{state} not sent: {all}");
    }
    let ready = heard.iter().position(|m| m.contains("READY=1")).unwrap();
    let stopping = heard.iter().position(|m| m.contains("STOPPING=1")).unwrap();
    assert!(ready < stopping);
}

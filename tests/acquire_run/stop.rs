//! How a run ends early: SIGKILL (the cut-off file, then `--resume`) and SIGTERM (a finished
//! file, and systemd's notifications over a real socket).

use super::{acquire, log, python_check, test_rmse};
use crate::common::{Killed, stderr};
use serde_json::Value;
use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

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
    let mut child = Command::new(crate::common::bin("acquire"))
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

#[test]
fn sigterm_finishes_the_file_and_systemd_hears_ready_status_watchdog_and_stopping() {
    use std::os::unix::net::UnixDatagram;
    let dir = tempfile::tempdir().unwrap();
    let sock_path = dir.path().join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let file = dir.path().join("term.mcap");
    let mut child = Command::new(crate::common::bin("acquire"))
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

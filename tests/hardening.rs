//! Regressions of the adversarial review: each test reproduces a fault the review found and
//! asserts the fixed behaviour (exit code, message naming the key, file or pose, nothing
//! lost or overwritten).

use crate::acquire_run::acquire;
use crate::common::{calibrate, d1, free_udp_port, start_sim_indicator, start_sim_robot, stderr};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn an_existing_split_file_of_the_output_is_refused_and_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("run.mcap");
    let split = dir.path().join("run-001.mcap.active");
    std::fs::write(&split, b"an earlier night's data").unwrap();
    let out = acquire(&[
        "--sim",
        "--points",
        "3",
        "--output",
        out_file.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("run-001.mcap.active"),
        "{}",
        stderr(&out)
    );
    assert_eq!(std::fs::read(&split).unwrap(), b"an earlier night's data");
    assert!(!out_file.exists());
}

#[test]
fn a_pose_file_with_a_pose_outside_the_workspace_is_refused_before_any_move() {
    let dir = tempfile::tempdir().unwrap();
    let poses = dir.path().join("poses.csv");
    // The second pose reaches down and forward: the cable point ends below the floor box.
    std::fs::write(
        &poses,
        "q1,q2,q3,q4,q5,q6\n0,0,0,0,30,0\n0,110,-10,0,90,0\n",
    )
    .unwrap();
    let out_file = dir.path().join("run.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "2",
        "--poses",
        poses.to_str().unwrap(),
        "--output",
        out_file.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let text = stderr(&out);
    assert!(text.contains("poses.csv: pose 2:"), "{text}");
    assert!(!out_file.exists() && !dir.path().join("run.mcap.active").exists());
}

/// A real-cell configuration for the indicator on `port`, EGM on `egm_port` and RWS at
/// `rws_url` (password from $ACQUIRE_HARDENING_PW).
fn cell_config(port: &str, egm_port: u16, rws_url: &str) -> String {
    format!(
        "[indicator]\nport = \"{port}\"\ntype = \"i32\"\nscale = 0.01\nbaud = 115200\n\
         [robot]\ncontroller = \"127.0.0.1\"\negm_bind = \"127.0.0.1:{egm_port}\"\n\
         rws_url = \"{rws_url}\"\nrws_password_env = \"ACQUIRE_HARDENING_PW\"\n"
    )
}

#[test]
fn a_wrong_rws_password_is_bad_configuration_found_before_ready() {
    let (_indicator, port) = start_sim_indicator();
    let egm_port = free_udp_port();
    let (_robot, rws_url) = start_sim_robot(egm_port);
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(&cfg, cell_config(&port, egm_port, &rws_url)).unwrap();
    let out_file = dir.path().join("run.mcap");
    let out = Command::new(crate::common::bin("acquire"))
        .args(["--config", cfg.to_str().unwrap(), "--points", "3"])
        .args(["--output", out_file.to_str().unwrap()])
        .env("ACQUIRE_HARDENING_PW", "not-the-password")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("rws_password_file"),
        "{}",
        stderr(&out)
    );
    assert!(
        !stderr(&out).contains("not-the-password"),
        "{}",
        stderr(&out)
    );
    assert!(!out_file.exists() && !dir.path().join("run.mcap.active").exists());
    // An unreachable controller is a missing device.
    std::fs::write(&cfg, cell_config(&port, egm_port, "http://127.0.0.1:9")).unwrap();
    let out = Command::new(crate::common::bin("acquire"))
        .args(["--config", cfg.to_str().unwrap(), "--points", "3"])
        .args(["--output", out_file.to_str().unwrap()])
        .env("ACQUIRE_HARDENING_PW", "robotics")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4), "{}", stderr(&out));
}

#[test]
fn sigterm_while_waiting_for_the_devices_ends_cleanly_without_a_log() {
    let (_indicator, port) = start_sim_indicator();
    let egm_port = free_udp_port();
    // A controller whose RWS answers but whose EGM stream goes elsewhere: the run waits.
    let (_robot, rws_url) = start_sim_robot(free_udp_port());
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(&cfg, cell_config(&port, egm_port, &rws_url)).unwrap();
    let out_file = dir.path().join("run.mcap");
    let child = Command::new(crate::common::bin("acquire"))
        .args(["--config", cfg.to_str().unwrap(), "--points", "3"])
        .args(["--output", out_file.to_str().unwrap()])
        .env("ACQUIRE_HARDENING_PW", "robotics")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the EGM port is taken the daemon has its handlers and waits for the devices.
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::net::UdpSocket::bind(("127.0.0.1", egm_port)).is_ok() {
        assert!(
            Instant::now() < deadline,
            "the daemon never bound its EGM port"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    let status = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(!out_file.exists() && !dir.path().join("run.mcap.active").exists());
}

#[test]
fn a_broken_standard_error_does_not_fail_a_finished_run() {
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("run.mcap");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let status = Command::new(crate::common::bin("acquire"))
        .args([
            "--sim",
            "--points",
            "3",
            "--output",
            out_file.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(full)
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(0));
    assert!(out_file.exists());
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let status = Command::new(crate::common::bin("calibrate"))
        .arg(d1())
        .stdout(Stdio::null())
        .stderr(full)
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(0));
}

#[test]
fn diagnostics_written_to_a_pipe_carry_no_colour_codes() {
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("run.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "2",
        "--output",
        out_file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(!stderr(&out).is_empty(), "the run logs something");
    assert!(!stderr(&out).contains('\u{1b}'), "{:?}", stderr(&out));
}

#[test]
fn the_global_config_flag_and_variable_reach_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("mine.toml");
    std::fs::write(&cfg, "[indicator]\nport = \"/dev/null\"\nbaud = 0\n").unwrap();
    let path = cfg.to_str().unwrap();
    for args in [
        vec!["-c", path, "indicator", "--count", "1"],
        vec!["indicator", "--config", path, "--count", "1"],
        vec!["--config", path, "robot", "--count", "1"],
    ] {
        let out = acquire(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).contains("mine.toml"),
            "{args:?}: {}",
            stderr(&out)
        );
    }
    let out = Command::new(crate::common::bin("acquire"))
        .args(["indicator", "--count", "1"])
        .env("ACQUIRE_CONFIG", path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("mine.toml"), "{}", stderr(&out));
    // calibrate is untouched by the daemon's variable.
    assert!(
        calibrate(&[d1().to_str().unwrap(), "--json"])
            .status
            .success()
    );
}

/// The built-in simulated cell's configuration with `table.key` set to `value` (TOML).
/// The simulated cell's configuration with its log directory (`output_dir`) in `dir`.
fn sim_logging_into(dir: &std::path::Path) -> std::path::PathBuf {
    let quoted = format!("{:?}", dir.to_str().unwrap());
    sim_with(dir, "acquire", "output_dir", &quoted)
}

fn sim_with(dir: &std::path::Path, table: &str, key: &str, value: &str) -> std::path::PathBuf {
    let mut doc: toml::Table = toml::from_str(cablecal_daemon::acquire::config::SIM).unwrap();
    let v: toml::Table = toml::from_str(&format!("v = {value}")).unwrap();
    doc.entry(table)
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .unwrap()
        .insert(key.into(), v["v"].clone());
    let path = dir.join(format!("{table}-{key}.toml"));
    std::fs::write(&path, toml::to_string(&doc).unwrap()).unwrap();
    path
}

#[test]
fn absurd_durations_rates_and_counts_are_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for (table, key, value) in [
        ("acquire", "move_timeout_s", "1e20"),
        ("acquire", "pose_timeout_s", "1e20"),
        ("acquire", "split_duration_s", "1e20"),
        ("acquire", "rws_min_interval_ms", "1e300"),
        ("acquire", "window_ms", "1e300"),
        ("acquire", "settle_window_ms", "1e300"),
        ("acquire", "min_egm_samples", "100000000"),
        ("indicator", "poll_hz", "1e-30"),
        ("indicator", "poll_hz", "1e10"),
        ("sim", "egm_cycle_ms", "1e300"),
        ("sim", "indicator_vanish_at_s", "[-1e300]"),
    ] {
        let cfg = sim_with(dir.path(), table, key, value);
        let out_file = dir.path().join("never.mcap");
        let out = acquire(&[
            "--sim",
            "--config",
            cfg.to_str().unwrap(),
            "--points",
            "3",
            "--output",
            out_file.to_str().unwrap(),
        ]);
        let text = stderr(&out);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{table}.{key} = {value}: {text}"
        );
        assert!(
            text.contains(&format!("[{table}] {key}")),
            "{table}.{key}: {text}"
        );
        assert!(!out_file.exists());
    }
    let out = acquire(&["--sim", "--points", "1000000000000"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--points"), "{}", stderr(&out));
}

#[test]
fn an_unusable_output_directory_is_bad_input_found_before_the_devices() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, b"not a directory").unwrap();
    let out_file = file.join("run.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "3",
        "--output",
        out_file.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let text = stderr(&out);
    assert!(
        text.contains("a-file") && text.contains("log's directory"),
        "{text}"
    );
    assert!(!text.contains("devices answering"), "{text}");
}

#[test]
fn help_lists_the_possible_values_examples_and_exit_codes() {
    let out = calibrate(&["--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "possible values: ekf, bas",
        "ekf-qibas, all",
        "[possible values: whitened, raw]",
        "hayati+compliance",
        "[possible values: dh, p0, tool, offsets]",
        "Validation:",
        "Examples:",
        "Exit codes:",
    ] {
        assert!(help.contains(needle), "{needle} missing from:\n{help}");
    }
    for bad in [
        vec!["--method", "lm,nope"],
        vec!["--coordinates", "diagonal"],
        vec!["--model", "dh+wobble"],
        vec!["--model", "dh+harmonic:0"],
        vec!["--model", "dh+harmonic:many"],
        vec!["--split", "kfold:1"],
    ] {
        let mut args = vec![d1().to_str().unwrap().to_string()];
        args.extend(bad.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = calibrate(&args);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {}", stderr(&out));
    }
    let out = acquire(&["--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("Exit codes:") && help.contains("4  a device missing"),
        "{help}"
    );
}

/// Writes a log of `run` holding only `points`: a run cut short.
fn write_log(
    path: &std::path::Path,
    run: &cablecal_log::records::RunMsg,
    points: &[cablecal_log::records::PointMsg],
) {
    let mut w = crate::common::log_writer(path, run);
    for p in points {
        w.write(cablecal_log::records::Topic::Point, 1, 1, p)
            .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_resume_after_a_tare_continues_in_a_new_session() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "4",
        "--output",
        whole.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let log = crate::acquire_run::log(&whole, false);
    let run = log.run.clone().unwrap();
    assert_eq!(run.tares, Some(0));
    // The same run cut after its second point.
    let partial = dir.path().join("partial.mcap");
    write_log(&partial, &run, &log.points[..2]);
    // The indicator is tared between the runs.
    cablecal_daemon::acquire::tare::record(dir.path()).unwrap();
    let rest = dir.path().join("rest.mcap");
    let out = acquire(&[
        "--sim",
        "--resume",
        partial.to_str().unwrap(),
        "--output",
        rest.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let resumed = crate::acquire_run::log(&rest, false);
    let new_session = resumed.run.unwrap().session;
    assert_eq!(new_session, format!("{}-tare1", run.session));
    assert!(resumed.points.iter().all(|p| p.session == new_session));
    assert_eq!(resumed.points.len(), 2);
}

/// What the systemd unit runs after a crash: the same command line, which finds the
/// unfinished log of its plan and continues it instead of starting over.
#[test]
fn a_restart_continues_the_unfinished_log_of_the_same_plan() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = sim_logging_into(dir.path());
    let cfg = cfg.to_str().unwrap();
    let whole = dir.path().join("whole.mcap");
    let out = acquire(&[
        "--sim",
        "--config",
        cfg,
        "--points",
        "4",
        "--output",
        whole.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let log = crate::acquire_run::log(&whole, false);
    // A crash after the first point: the run's .active file with one point.
    let crashed = dir.path().join("crashed.mcap");
    write_log(&crashed, log.run.as_ref().unwrap(), &log.points[..1]);
    std::fs::rename(&crashed, dir.path().join("crashed.mcap.active")).unwrap();
    let before: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    let out = acquire(&[
        "--sim",
        "--config",
        cfg,
        "--points",
        "4",
        "--resume-unfinished",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let new: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| !before.contains(p) && p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    assert_eq!(new.len(), 1, "{new:?}");
    let resumed = crate::acquire_run::log(&new[0], false);
    let run = resumed.run.unwrap();
    let from = run.resumed_from.clone();
    assert!(
        from.as_deref()
            .is_some_and(|f| f.ends_with("crashed.mcap.active")),
        "{from:?} {}",
        stderr(&out)
    );
    assert_eq!(run.session, log.run.unwrap().session);
    assert_eq!(resumed.points.len(), 3, "the three poses the crash left");
    // Now the plan is done: the same command starts a new plan.
    let out = acquire(&[
        "--sim",
        "--config",
        cfg,
        "--points",
        "4",
        "--resume-unfinished",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
}

/// The daemon records the plan's pose groups (clusters of nearby wrist orientations) on
/// every point, and `calibrate --split blocks` holds them out one by one.
#[test]
fn a_daemon_log_carries_the_plans_pose_groups_for_grouped_validation() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("grouped.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "64",
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let log = crate::acquire_run::log(&file, false);
    let run = log.run.unwrap();
    assert_eq!(run.pose_groups.len(), 64);
    let groups: std::collections::BTreeSet<usize> = run.pose_groups.iter().copied().collect();
    assert_eq!(groups.len(), 8, "about the square root of the plan's size");
    assert!(
        log.points
            .iter()
            .all(|p| p.group == Some(run.pose_groups[p.pose_index]))
    );
    let out = calibrate(&[file.to_str().unwrap(), "--split", "blocks", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: cablecal_core::report::Report = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc.split.folds, 8);
    let pooled = doc.results[0].pooled.after.as_ref().expect("pooled after");
    assert!(pooled.rmse < 0.05, "{pooled:?}");
}

/// Second review (reliability-2026-12), items 6, 20 and 26: nothing left to fit, an
/// absurd number of repeats, and a dangling `.active` link are bad input (exit 2) with
/// a message that says what, never a panic or a failure worth a restart.
#[test]
fn nothing_to_fit_absurd_repeats_and_a_dangling_active_link_are_bad_input() {
    let d1 = d1();
    let d1 = d1.to_str().unwrap();
    for args in [
        vec!["--fix", "dh,p0,tool,offsets"],
        vec!["--fix", "dh,p0,tool,offsets", "--method", "all"],
    ] {
        let mut all = vec![d1];
        all.extend(args);
        let out = calibrate(&all);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(
            stderr(&out).contains("nothing left to fit"),
            "{}",
            stderr(&out)
        );
    }
    let out = calibrate(&[d1, "--repeats", "100000000"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("--repeats 100000000: 1 to 1000"),
        "{}",
        stderr(&out)
    );
    #[cfg(unix)]
    {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("run.mcap");
        std::os::unix::fs::symlink(
            dir.path().join("elsewhere"),
            dir.path().join("run.mcap.active"),
        )
        .unwrap();
        let out = acquire(&[
            "--sim",
            "--points",
            "2",
            "--output",
            first.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(
            stderr(&out).contains("run.mcap.active: exists already"),
            "{}",
            stderr(&out)
        );
    }
}

/// Second review, items 22 and 23: a copy of an input under another name is read once, and
/// `--validate` with (a copy of) a training input says its figure is no validation.
#[test]
fn copies_of_an_input_are_read_once_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("D1copy.csv");
    std::fs::copy(d1(), &copy).unwrap();
    let (d1, copy) = (d1(), copy.to_str().unwrap().to_string());
    let out = calibrate(&[d1.to_str().unwrap(), &copy, "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: cablecal_core::report::Report = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc.points, 120);
    assert!(
        stderr(&out).contains("the same bytes as"),
        "{}",
        stderr(&out)
    );
    let out = calibrate(&[d1.to_str().unwrap(), "--validate", &copy]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("not a validation"),
        "{}",
        stderr(&out)
    );
}

/// Second review, item 10: a result that cannot be written to standard output (a full
/// disk) is exit 1 naming standard output; a reader that closes the pipe early is not.
#[cfg(target_os = "linux")]
#[test]
fn a_full_standard_output_is_a_failure_and_a_closed_pipe_is_not() {
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    let d1 = d1();
    let out = Command::new(crate::common::bin("calibrate"))
        .args([d1.to_str().unwrap(), "--json"])
        .stdout(full())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("cannot write standard output"),
        "{}",
        stderr(&out)
    );
    let out = Command::new(crate::common::bin("acquire"))
        .arg("--print-default-config")
        .stdout(full())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let mut child = Command::new(crate::common::bin("calibrate"))
        .args([d1.to_str().unwrap(), "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    assert_eq!(child.wait().unwrap().code(), Some(0));
}

/// Review item 14: a second `acquire --resume-unfinished` in the directory of a run that is
/// still writing its log is refused (exit 2, naming the holder) instead of resuming that
/// log and measuring its poses again; the first run is not disturbed.
#[test]
fn a_second_run_in_a_busy_log_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = sim_logging_into(dir.path());
    let cfg = cfg.to_str().unwrap();
    let args = ["--sim", "--config", cfg, "--points", "400", "--no-progress"];
    let mut first = Command::new(crate::common::bin("acquire"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let writing = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with(".mcap.active"))
    };
    let deadline = Instant::now() + Duration::from_secs(60);
    while !writing() && Instant::now() < deadline && first.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(writing(), "the first run never started its log");
    let mut second_args = args.to_vec();
    second_args.push("--resume-unfinished");
    let second = acquire(&second_args);
    let _ = Command::new("kill").arg(first.id().to_string()).status();
    let _ = first.wait();
    assert_eq!(second.status.code(), Some(2), "{}", stderr(&second));
    assert!(
        stderr(&second).contains("another acquire"),
        "{}",
        stderr(&second)
    );
}

/// Review item 24: an IRB 120 log calibrated with `--robot ur10.toml` gave exit 0 and a
/// "test" figure of 0.008 mm with only the generic warning. The log's recorded robot file
/// is now compared with the one given, and another model is named.
#[test]
fn a_log_calibrated_with_another_robot_model_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("irb.mcap");
    let out = acquire(&[
        "--sim",
        "--points",
        "40",
        "--no-progress",
        "--output",
        log.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let ur10 = crate::common::robot_file("ur10.toml");
    let out = calibrate(&[log.to_str().unwrap(), "--robot", &ur10, "--split", "none"]);
    let text = stderr(&out);
    assert!(
        text.contains("was recorded with the robot") && text.contains("is another model"),
        "{text}"
    );
    assert!(text.contains("a2 ") && text.contains("UR10"), "{text}");
    // With the robot it was recorded with (calibrated or not) nothing is said.
    for robot in ["irb120.toml", "irb120_table4.toml"] {
        let file = crate::common::robot_file(robot);
        let out = calibrate(&[log.to_str().unwrap(), "--robot", &file, "--split", "none"]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(!stderr(&out).contains("another model"), "{}", stderr(&out));
    }
}

/// Review item 4: a `--validate` CSV without a session column got the first training
/// file's label, so a recording with a new cable zero (the sensor re-attached) was judged
/// with the trained zero: 0.41 mm reported instead of 0.19. Its zero is now refitted, so a
/// validation with every length moved by 50 mm reads as the unmoved one.
#[test]
fn a_validation_recording_with_a_new_cable_zero_gets_it_refitted() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(d1()).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().trim_end().to_string();
    let rows: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
    let write = |name: &str, rows: &[&str], add: f64| {
        let mut out = format!("{header}\n");
        for r in rows {
            let mut cells: Vec<String> = r.trim_end().split(',').map(str::to_string).collect();
            let l: f64 = cells.last().unwrap().parse().unwrap();
            *cells.last_mut().unwrap() = format!("{:.4}", l + add);
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        let path = dir.path().join(name);
        std::fs::write(&path, out).unwrap();
        path.to_str().unwrap().to_string()
    };
    let a = write("A.csv", &rows[..80], 0.0);
    let b = write("B.csv", &rows[80..], 0.0);
    let b50 = write("B50.csv", &rows[80..], 50.0);
    let after = |v: &str| {
        let out = calibrate(&[&a, "--validate", v, "--json"]);
        assert!(out.status.success(), "{}", stderr(&out));
        let doc: cablecal_core::report::Report = serde_json::from_slice(&out.stdout).unwrap();
        let validation = doc.results[0].validation.as_ref();
        validation.expect("a validation").after.rmse
    };
    let (same, moved) = (after(&b), after(&b50));
    assert!(
        (moved - same).abs() < 0.01,
        "{same} mm, moved zero {moved} mm"
    );
}

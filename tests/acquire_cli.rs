//! The `acquire` commissioning commands against the standalone simulated indicator, as a
//! technician would run them.

use crate::common::{Killed, free_udp_port, start_sim_indicator, start_sim_indicator_with, stderr};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn acquire(args: &[&str]) -> std::process::Output {
    Command::new(crate::common::bin("acquire"))
        .args(args)
        .output()
        .expect("acquire runs")
}

#[test]
fn indicator_command_prints_json_lines_from_the_simulator() {
    let (_sim, port) = start_sim_indicator();
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(&cfg, format!("[indicator]\nport = \"{port}\"\ntype = \"i32\"\nscale = 0.01\nbaud = 115200\npoll_hz = 50\n")).unwrap();
    let start = Instant::now();
    let out = acquire(&[
        "indicator",
        "--config",
        cfg.to_str().unwrap(),
        "--count",
        "20",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert_eq!(lines.len(), 20);
    let mut last_mono = 0;
    for l in &lines {
        assert!(l["t_wall"].as_str().unwrap().ends_with('Z'));
        let mono = l["t_mono_ns"].as_u64().unwrap();
        assert!(mono > last_mono, "monotonic stamps increase");
        last_mono = mono;
        let v = l["value"].as_f64().unwrap();
        assert!((449.0..=551.0).contains(&v), "{v}");
        assert_eq!(l["unit"], "mm");
        assert!(l["rtt_ms"].as_f64().unwrap() > 0.0);
    }
    assert!(
        stderr(&out).contains("20 readings from 20 polls"),
        "{}",
        stderr(&out)
    );
    assert!(start.elapsed() < Duration::from_secs(30));
}

/// Review item 13: a tare from a shell was counted in `./recordings`, where the service's
/// resume never looks. It is now counted only in a directory named for it (`--log-dir`,
/// `[acquire] output_dir` or the service's `$STATE_DIRECTORY`), and refused before anything
/// is sent when there is none.
#[test]
fn a_tare_is_counted_beside_the_logs_it_concerns_or_not_sent() {
    let dir = tempfile::tempdir().unwrap();
    let table = "[indicator]\ntype = \"i32\"\nscale = 0.01\nbaud = 115200\ntare_register = 8\ntare_value = 1\n";
    let sim_cfg = dir.path().join("sim.toml");
    // The simulator makes its own port; the key is still required.
    std::fs::write(&sim_cfg, format!("{table}port = \"unused\"\n")).unwrap();
    let (_sim, port) = start_sim_indicator_with(Some(&sim_cfg));
    let cfg = dir.path().join("tare.toml");
    std::fs::write(&cfg, format!("{table}port = \"{port}\"\n")).unwrap();
    let logs = dir.path().join("logs");
    std::fs::create_dir(&logs).unwrap();
    let tare = |extra: &[&str], state: Option<&std::path::Path>| {
        let mut c = Command::new(crate::common::bin("acquire"));
        c.current_dir(dir.path()).env_remove("STATE_DIRECTORY");
        if let Some(s) = state {
            c.env("STATE_DIRECTORY", s);
        }
        c.args(["indicator", "--config", cfg.to_str().unwrap(), "--tare"]);
        c.args(extra).output().expect("acquire runs")
    };
    // From a shell, with nothing naming the directory: refused, nothing counted anywhere.
    let out = tare(&[], None);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--log-dir"), "{}", stderr(&out));
    assert!(!dir.path().join("recordings").exists());
    // A directory that does not exist is refused too.
    let gone = dir.path().join("gone");
    let out = tare(&["--log-dir", gone.to_str().unwrap()], None);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    // Named by the flag, or by the service's state directory: counted there.
    let out = tare(&["--log-dir", logs.to_str().unwrap()], None);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = tare(&[], Some(&logs));
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(cablecal_daemon::acquire::tare::count(&logs), 2);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("tare 2 counted in"), "{said}");
    // --log-dir means nothing without --tare.
    let out = acquire(&["indicator", "--log-dir", logs.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

#[test]
fn bad_configuration_is_refused_before_any_poll() {
    let dir = tempfile::tempdir().unwrap();
    for (text, key) in [
        (
            "[indicator]\nport = \"/dev/null\"\ntype = \"u64\"\n",
            "type",
        ),
        (
            "[indicator]\nport = \"/dev/null\"\ntype = \"u16\"\ncount = 2\n",
            "count",
        ),
        ("[indicator]\nport = \"/dev/null\"\nbaud = 0\n", "baud"),
        ("[indicator]\nbaud = 9600\n", "port"),
        ("[indicator]\nport = \"/dev/null\"\nspeed = 9600\n", "speed"),
    ] {
        let cfg = dir.path().join("bad.toml");
        std::fs::write(&cfg, text).unwrap();
        let out = acquire(&[
            "indicator",
            "--config",
            cfg.to_str().unwrap(),
            "--count",
            "1",
        ]);
        assert_eq!(out.status.code(), Some(2), "{text}: {}", stderr(&out));
        assert!(
            stderr(&out).contains(key) && stderr(&out).contains("bad.toml"),
            "{}",
            stderr(&out)
        );
        assert!(out.stdout.is_empty(), "nothing polled");
    }
    let cfg = dir.path().join("missing-device.toml");
    std::fs::write(
        &cfg,
        "[indicator]\nport = \"/dev/serial/by-id/usb-absent\"\n",
    )
    .unwrap();
    let out = acquire(&["indicator", "--config", cfg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("/dev/serial/by-id/usb-absent"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn print_default_config_is_the_documented_example() {
    let out = acquire(&["--print-default-config"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("[indicator]") && text.contains("word_order"));
}

#[test]
fn robot_command_reads_the_simulated_egm_stream() {
    let port = free_udp_port();
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(
        &cfg,
        format!("[robot]\negm_bind = \"127.0.0.1:{port}\"\ncontroller = \"127.0.0.1\"\n"),
    )
    .unwrap();
    let sim = Command::new(crate::common::bin("acquire"))
        .args(["sim-robot", "--egm-target", &format!("127.0.0.1:{port}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("sim-robot starts");
    let _sim = Killed(sim);
    let out = acquire(&[
        "robot",
        "--config",
        cfg.to_str().unwrap(),
        "--count",
        "50",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    assert_eq!(lines.len(), 50);
    let mut last = 0;
    for l in &lines {
        assert_eq!(l["joints_deg"].as_array().unwrap().len(), 6);
        let seq = l["seq"].as_u64().unwrap();
        assert!(seq > last);
        last = seq;
        assert!(l["robot_time_s"].as_f64().unwrap() > 1.6e9);
        assert!(
            l["t_mono_ns"].as_u64().unwrap() > 0 && l["t_wall"].as_str().unwrap().ends_with('Z')
        );
    }
    assert!(stderr(&out).contains("50 EGM messages"), "{}", stderr(&out));
}

#[test]
fn robot_command_reads_the_joint_target_over_rws_when_configured() {
    let egm = crate::common::free_udp_port();
    let (_sim, rws) = crate::common::start_sim_robot(egm);
    let dir = tempfile::tempdir().unwrap();
    let pw = dir.path().join("rws-password");
    std::fs::write(&pw, "robotics\n").unwrap();
    let cfg = dir.path().join("acquire.toml");
    std::fs::write(
        &cfg,
        format!("[robot]\negm_bind = \"127.0.0.1:{egm}\"\ncontroller = \"127.0.0.1\"\nrws_url = \"{rws}\"\nrws_password_file = \"{}\"\n", pw.display()),
    )
    .unwrap();
    let out = acquire(&["robot", "--config", cfg.to_str().unwrap(), "--count", "5"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("RWS joint target: ["), "{text}");
    assert!(
        !text.contains("robotics") && !stderr(&out).contains("robotics"),
        "the password is never printed"
    );
    let missing = dir.path().join("missing.toml");
    std::fs::write(&missing, format!("[robot]\ncontroller = \"127.0.0.1\"\nrws_url = \"{rws}\"\nrws_password_env = \"ACQUIRE_TEST_UNSET_VARIABLE\"\n")).unwrap();
    let out = acquire(&[
        "robot",
        "--config",
        missing.to_str().unwrap(),
        "--count",
        "1",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("rws_password_env"),
        "{}",
        stderr(&out)
    );
}

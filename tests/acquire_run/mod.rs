//! The acquisition daemon end to end on the simulated cell: a run's log read by
//! `calibrate` and by the official MCAP Python library (`log`), SIGKILL and `--resume`,
//! SIGTERM and systemd's notifications (`stop`), injected faults and split files
//! (`faults`), bad configuration, missing devices and the systemd unit (`config`), and the
//! exported pose plan (`plan`), the ROS 2 bag export (`ros2`) and the stop rules
//! (`until`).

mod axes;
mod config;
mod faults;
mod live;
mod log;
mod plan;
mod ros2;
mod stop;
mod until;

use crate::common::calibrate;
use cablecal_daemon::acquire::config::SIM;
use cablecal_log::reader::{LogContents, read_log};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub(crate) fn acquire(args: &[&str]) -> Output {
    Command::new(crate::common::bin("acquire"))
        .args(args)
        .output()
        .expect("acquire runs")
}

/// `acquire --sim --config CFG --points N --output FILE`, which must succeed.
pub(crate) fn acquire_sim(cfg: &Path, points: usize, file: &Path) {
    let out = acquire(&[
        "--sim",
        "--config",
        cfg.to_str().unwrap(),
        "--points",
        &points.to_string(),
        "--output",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", crate::common::stderr(&out));
}

pub(crate) fn python_check(args: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/independent/mcap_check.py");
    let out = Command::new(crate::common::python())
        .arg(script)
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(out.status.success(), "{}", crate::common::stderr(&out));
    serde_json::from_slice(&out.stdout).expect("the checker prints JSON")
}

pub(crate) fn log(path: &Path, raw: bool) -> LogContents {
    let bytes = std::fs::read(path).unwrap();
    read_log(&bytes, raw).unwrap()
}

pub(crate) fn test_rmse(inputs: &[&str]) -> (f64, Value) {
    let mut args = inputs.to_vec();
    args.push("--json");
    let out = calibrate(&args);
    assert!(out.status.success(), "{}", crate::common::stderr(&out));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rmse = doc["results"][0]["after"]["test"]["rmse"].as_f64().unwrap();
    (rmse, doc)
}

pub(crate) fn sim_config(dir: &Path, sim_overrides: &[(&str, &str)]) -> PathBuf {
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

//! Golden outputs: documents recorded once and compared bit for bit afterwards, so that a
//! change meant to keep behaviour (a refactor) is shown to keep it. Each case is a
//! `calibrate --json` run on shipped data; its timings (`seconds`) are the only keys left
//! out. The log case reads a daemon log written by commit 85d433d
//! (`fixtures/logs/sim-50-85d433d.mcap`, `acquire --sim --points 50`) with today's reader.
//!
//! After a change that is meant to move results, rerun with `CABLECAL_BLESS=1` and review
//! the diff of `fixtures/golden/` in the commit.

use crate::common::{Schema, assert_valid, fixture, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;

const D1: &str = "fixtures/robotcali/RobotCali_Sheet1_120pts.csv";
const SERIES_B: &str = "fixtures/ipa-ur10-tracker/measurements_joint_configurations.csv";
const MAPPING: &str = "config/mappings/ipa-ur10-tracker.toml";
const LOG: &str = "fixtures/logs/sim-50-85d433d.mcap";

/// A golden case: its file name, the arguments (without `--json`) and the rayon threads
/// (`None`: the machine's).
struct Case {
    name: &'static str,
    args: Vec<String>,
    threads: Option<usize>,
}

fn case(name: &'static str, args: &[&str], threads: Option<usize>) -> Case {
    let args = args.iter().map(|a| a.to_string()).collect();
    Case {
        name,
        args,
        threads,
    }
}

/// The cases of issue 24: the paper's data under its three usual checks, the UR10 series
/// as a pose and as points, a forced model, a synthetic pose cell, one single-threaded
/// run and a daemon log.
fn cases() -> Vec<Case> {
    let ur10 = "config/robots/ur10.toml";
    let tracker = ["--robot", ur10, "--mapping", MAPPING, SERIES_B];
    let with = |extra: &[&'static str]| [&tracker[..], extra].concat();
    vec![
        case("d1-blocks", &[D1, "--split", "blocks"], None),
        case("d1-random", &[D1, "--split", "random"], None),
        case("d1-method-all", &[D1, "--method", "all"], None),
        case("d1-dh-harmonic3", &[D1, "--model", "dh+harmonic:3"], None),
        case("d1-blocks-1-thread", &[D1, "--split", "blocks"], Some(1)),
        case("ur10-pose", &tracker, None),
        case(
            "ur10-point-groups5",
            &with(&["--measurement", "point", "--split", "groups:5"]),
            None,
        ),
        case(
            "synthetic-pose",
            &[
                "--synthetic",
                "300",
                "--measurement",
                "pose",
                "--robot",
                ur10,
            ],
            None,
        ),
        case("sim-log-50", &[LOG], None),
    ]
}

/// `document` without its timings: every key `seconds`, at any depth.
fn without_timings(document: &mut serde_json::Value) {
    match document {
        serde_json::Value::Object(map) => {
            map.remove("seconds");
            map.values_mut().for_each(without_timings);
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(without_timings),
        _ => {}
    }
}

fn golden_path(name: &str) -> PathBuf {
    fixture("golden").join(format!("{name}.json"))
}

/// Compares `text` (pretty JSON, newline-terminated) with the golden file of `name`, or
/// writes it there under `CABLECAL_BLESS`. Returns the first differing line, if any.
fn compare(name: &str, text: &str) -> Option<String> {
    let path = golden_path(name);
    if std::env::var_os("CABLECAL_BLESS").is_some() {
        std::fs::write(&path, text).unwrap();
    }
    let golden = std::fs::read_to_string(&path).unwrap_or_default();
    if golden == text {
        return None;
    }
    let first = golden
        .lines()
        .zip(text.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(golden.lines().count().min(text.lines().count()));
    Some(format!(
        "{}: line {}: golden {:?}, now {:?}",
        path.display(),
        first + 1,
        golden.lines().nth(first).unwrap_or("<end>"),
        text.lines().nth(first).unwrap_or("<end>")
    ))
}

/// The golden text of one case: its arguments, then its document.
fn run(case: &Case) -> String {
    let mut command = Command::new(crate::common::bin("calibrate"));
    command
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(&case.args)
        .arg("--json");
    if let Some(n) = case.threads {
        command.env("RAYON_NUM_THREADS", n.to_string());
    }
    let out = command.output().expect("calibrate runs");
    let args: Vec<&str> = case.args.iter().map(String::as_str).collect();
    assert!(out.status.success(), "{}: {}", case.name, stderr(&out));
    assert_valid(Schema::Report, &out.stdout, &args);
    let mut document: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    without_timings(&mut document);
    let golden = serde_json::json!({ "args": &case.args, "document": document });
    serde_json::to_string_pretty(&golden).unwrap() + "\n"
}

#[test]
fn calibrate_documents_are_the_recorded_ones_bit_for_bit() {
    let failures: Vec<String> = cases()
        .iter()
        .filter_map(|case| compare(case.name, &run(case)))
        .collect();
    assert!(
        failures.is_empty(),
        "documents differ from fixtures/golden (CABLECAL_BLESS=1 rewrites them):\n{}",
        failures.join("\n")
    );
}

#[test]
fn the_log_written_by_an_earlier_main_reads_into_the_same_points() {
    let bytes = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join(LOG)).unwrap();
    let log = cablecal_log::reader::read_log(&bytes, false).expect("the log reads");
    assert_eq!(log.points.len(), 50);
    let text = serde_json::to_string_pretty(&log.points).unwrap() + "\n";
    if let Some(diff) = compare("sim-log-50-points", &text) {
        panic!("{diff}");
    }
}

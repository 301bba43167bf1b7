//! The `calibrate` command line: its JSON contract, its outputs and its refusals.

use crate::common::{calibrate, d1, fixture, stderr};
use cablecal_core::report::Report;
use cablecal_core::report::document::{Input, MetricsDoc, XyzCheckDoc};
use std::fs;

/// The `--json` document of a run, read as the contract's types.
fn json_of(args: &[&str]) -> Report {
    let out = calibrate(args);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).expect("stdout is the JSON contract's document")
}

fn assert_metrics(m: &MetricsDoc) {
    for (key, v) in [
        ("rmse", m.rmse),
        ("std_paper", m.std_paper),
        ("std", m.std),
        ("max", m.max),
    ] {
        assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
    }
}

/// The x, y, z check of a document, which it must have.
fn xyz_check(doc: &Report) -> &XyzCheckDoc {
    doc.xyz_check.as_ref().expect("an xyz check")
}

#[test]
fn json_output_follows_the_contract() {
    let path = d1();
    let doc = json_of(&[path.to_str().unwrap(), "--method", "lm,ekf-qibas", "--json"]);
    assert_eq!(doc.input, Input::One(path.to_str().unwrap().into()));
    assert_eq!(doc.points, 120);
    let methods: Vec<&str> = doc.results.iter().map(|r| r.method.as_str()).collect();
    assert_eq!(methods, ["lm", "ekf-qibas"]);
    for r in &doc.results {
        assert!(r.seconds > 0.0);
        assert!(r.iterations > 0);
        for phase in [&r.before, &r.after] {
            assert_metrics(&phase.train);
            assert_metrics(phase.test.as_ref().expect("a random split tests"));
        }
        assert_eq!(r.parameters.dh.len(), 6);
        assert!(r.parameters.p0_mm.is_some(), "a cable has an anchor");
        assert!(r.repeats.is_none(), "a single split has no repeats list");
    }
    assert_eq!(doc.identifiability.structural_rank, 22);
}

#[test]
fn repeats_report_means_and_every_split() {
    let path = d1();
    let doc = json_of(&[path.to_str().unwrap(), "--repeats", "3", "--json"]);
    let r = &doc.results[0];
    let reps = r.repeats.as_ref().expect("a repeats list");
    assert_eq!(reps.len(), 3);
    let test_rmse = |t: &cablecal_core::report::document::TrainTest| t.test.as_ref().unwrap().rmse;
    let mean: f64 = reps.iter().map(|x| test_rmse(&x.after)).sum::<f64>() / 3.0;
    assert!((mean - test_rmse(&r.after)).abs() < 1e-12);
    let seeds: Vec<Option<u64>> = reps.iter().map(|x| x.seed).collect();
    assert_eq!(seeds, [Some(42), Some(43), Some(44)]);
}

#[test]
fn split_none_has_no_test_metrics_and_kfold_tests_every_point() {
    let path = d1();
    let doc = json_of(&[path.to_str().unwrap(), "--split", "none", "--json"]);
    assert!(doc.results[0].after.test.is_none());
    let doc = json_of(&[path.to_str().unwrap(), "--split", "kfold:4", "--json"]);
    assert_eq!(doc.results[0].repeats.as_ref().map(Vec::len), Some(4));
}

#[test]
fn output_file_is_a_robot_file_that_seeds_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("calibrated.toml");
    let path = d1();
    let first = json_of(&[
        path.to_str().unwrap(),
        "--split",
        "none",
        "--json",
        "--output",
        out.to_str().unwrap(),
    ]);
    let text = fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("[[joint]]") && text.contains("anchor_mm"),
        "{text}"
    );
    let again = json_of(&[
        path.to_str().unwrap(),
        "--split",
        "none",
        "--json",
        "--robot",
        out.to_str().unwrap(),
    ]);
    // With the calibrated robot as nominal, fitting only the anchor already gives the
    // calibrated accuracy.
    let after = first.results[0].after.train.rmse;
    let before = again.results[0].before.train.rmse;
    assert!(
        (before - after).abs() < 1e-3 * after.max(1e-3),
        "{before} vs {after}"
    );
}

#[test]
fn report_writes_svg_plots() {
    let dir = tempfile::tempdir().unwrap();
    let path = d1();
    let out = calibrate(&[
        path.to_str().unwrap(),
        "--method",
        "all",
        "--report",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    for name in ["residuals.svg", "histogram.svg", "convergence.svg"] {
        let svg = fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{name}");
        assert!(
            svg.contains("ekf-qibas"),
            "{name} has a legend entry per method"
        );
    }
}

#[test]
fn terminal_output_has_the_paper_tables() {
    let path = d1();
    let out = calibrate(&[path.to_str().unwrap(), "--method", "all"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "RMSE",
        "STD (paper)",
        "MAX",
        "before",
        "ekf-qibas",
        "alpha/deg",
        "to converge",
        "d2",
    ] {
        assert!(text.contains(needle), "missing {needle:?}");
    }
    assert!(text.contains("structural rank 22"), "{text}");
}

fn assert_refused(args: &[&str], needles: &[&str]) {
    let out = calibrate(args);
    assert_eq!(
        out.status.code(),
        Some(2),
        "args {args:?}: {}",
        stderr(&out)
    );
    let err = stderr(&out);
    for n in needles {
        assert!(err.contains(n), "args {args:?}: {err:?} lacks {n:?}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_cells_are_refused_with_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let out_toml = dir.path().join("never.toml");
    let cases = [
        (
            "nan.csv",
            "q1,q2,q3,q4,q5,q6,L\n0,0,0,0,0,0,500\n0,0,0,0,NaN,0,500\n",
            vec!["nan.csv:3", "q5"],
        ),
        (
            "text.csv",
            "q1,q2,q3,q4,q5,q6,L\n0,0,0,zero,0,0,500\n",
            vec!["text.csv:2", "q4"],
        ),
        (
            "missing.csv",
            "q1,q2,q3,q4,q5,L\n0,0,0,0,0,500\n",
            vec!["missing.csv:1", "q6"],
        ),
        (
            "dup.csv",
            "q1,q2,q3,q4,q5,q6,L,L\n0,0,0,0,0,0,500,500\n",
            vec!["dup.csv:1", "duplicate"],
        ),
        (
            "short.csv",
            "q1,q2,q3,q4,q5,q6,L\n0,0,0,0,0,0\n",
            vec!["short.csv:2", "cells"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = dir.path().join(name);
        fs::write(&p, text).unwrap();
        assert_refused(
            &[p.to_str().unwrap(), "--output", out_toml.to_str().unwrap()],
            &needles,
        );
    }
    assert!(!out_toml.exists(), "nothing is written on bad input");
}

#[test]
fn too_few_points_and_bad_options_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let small = dir.path().join("small.csv");
    let text = fs::read_to_string(fixture("robotcali/RobotCali_Sheet2_10pts.csv")).unwrap();
    fs::write(&small, text).unwrap();
    assert_refused(
        &[small.to_str().unwrap()],
        &["training points", "parameters"],
    );
    let path = d1();
    let p = path.to_str().unwrap();
    assert_refused(&[p, "--method", "newton"], &["unknown method", "newton"]);
    assert_refused(&[p, "--split", "halves"], &["unknown split"]);
    assert_refused(&[p, "--fix", "dh,wrist"], &["wrist"]);
    assert_refused(
        &[p, "--robot", "/nonexistent/robot.toml"],
        &["/nonexistent/robot.toml"],
    );
    let bad_robot = dir.path().join("robot.toml");
    fs::write(&bad_robot, "name = \"x\"\n[[joint]]\nalpha_deg = 0\n").unwrap();
    assert_refused(
        &[p, "--robot", bad_robot.to_str().unwrap()],
        &["robot.toml"],
    );
    assert_refused(&["/nonexistent/data.csv"], &["/nonexistent/data.csv"]);
    assert_refused(&[], &["INPUTS"]);
}

/// D1's x, y, z are the controller's flange at its unrounded joints: the automatic
/// position model uses them, says so and why; asked for, the kinematic one does not look
/// at them; a file without them is kinematic, and refused when xyz is asked for.
#[test]
fn the_position_model_uses_xyz_when_they_check_out_and_says_so() {
    let path = d1();
    let doc = json_of(&[path.to_str().unwrap(), "--json"]);
    assert_eq!(doc.position_model, "xyz-anchored");
    let check = xyz_check(&doc);
    assert_eq!(check.verdict, "used");
    assert_eq!(check.points, 120);
    assert_eq!(check.joint_step_deg[3], 0.1);
    let ratio = check.rms_mm / check.expected_mm;
    assert!((0.8..1.25).contains(&ratio), "{check:?}");
    let forced = json_of(&[path.to_str().unwrap(), "--anchor-xyz", "--json"]);
    assert_eq!(forced.position_model, "xyz-anchored");
    let plain = json_of(&[
        path.to_str().unwrap(),
        "--position-model",
        "kinematic",
        "--json",
    ]);
    assert_eq!(plain.position_model, "kinematic");
    assert!(plain.xyz_check.is_none());
    let table = calibrate(&[path.to_str().unwrap()]);
    assert!(
        String::from_utf8_lossy(&table.stdout)
            .contains("Position model: xyz-anchored (x, y, z stand in"),
        "{}",
        String::from_utf8_lossy(&table.stdout)
    );
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("noxyz.csv");
    let mut text = String::from("q1,q2,q3,q4,q5,q6,L\n");
    for line in fs::read_to_string(&path).unwrap().lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        text.push_str(&cells[3..].join(","));
        text.push('\n');
    }
    fs::write(&p, text).unwrap();
    let none = json_of(&[p.to_str().unwrap(), "--json"]);
    assert_eq!(none.position_model, "kinematic");
    assert_eq!(xyz_check(&none).verdict, "missing");
    assert_refused(&[p.to_str().unwrap(), "--anchor-xyz"], &["x, y, z"]);
    assert_refused(
        &[p.to_str().unwrap(), "--position-model", "xyz"],
        &["x, y, z"],
    );
    let out = calibrate(&[
        p.to_str().unwrap(),
        "--method",
        "rbf",
        "--output",
        dir.path().join("r.toml").to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "rbf cannot be written as a robot: {}",
        stderr(&out)
    );
}

/// A calibrated robot file records the controller's table, so that it can be the nominal
/// robot of a later run on x, y, z data (the check of a calibration on a new recording
/// with `--robot ... --fix dh,tool`); without that table its x, y, z disagree with the
/// calibrated joints' flange, and the automatic model says so and stays kinematic.
#[test]
fn a_calibrated_robot_file_keeps_the_controllers_table_for_xyz() {
    let path = d1();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cal.toml");
    let run = calibrate(&[path.to_str().unwrap(), "--output", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = fs::read_to_string(&out).unwrap();
    assert_eq!(text.matches("[[controller_joint]]").count(), 6, "{text}");
    let args = |robot: &str| {
        json_of(&[
            path.to_str().unwrap(),
            "--robot",
            robot,
            "--fix",
            "dh,tool",
            "--split",
            "none",
            "--json",
        ])
    };
    let again = args(out.to_str().unwrap());
    assert_eq!(xyz_check(&again).verdict, "used", "{:?}", again.xyz_check);
    let bare = dir.path().join("bare.toml");
    fs::write(&bare, &text[..text.find("[[controller_joint]]").unwrap()]).unwrap();
    let mixed = args(bare.to_str().unwrap());
    assert_eq!(mixed.position_model, "kinematic");
    let verdict = &xyz_check(&mixed).verdict;
    assert_eq!(verdict, "inconsistent", "{:?}", mixed.xyz_check);
}

//! `acquire plan --export`: the plan a run would measure, exported, then measured from the
//! export with `--poses`.

use super::{acquire, log};
use crate::common::stderr;
use cablecal_export::rapid::parse_joint_targets;

/// The poses of an exported plan CSV, as `acquire --poses` reads them.
fn csv_poses(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('q'))
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn an_exported_plan_is_the_runs_plan_and_measures_exactly_those_poses() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, module) = (dir.path().join("plan.csv"), dir.path().join("plan.mod"));
    for file in [&csv, &module] {
        let out = acquire(&[
            "plan",
            "--sim",
            "--points",
            "24",
            "--export",
            file.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let exported = csv_poses(&std::fs::read_to_string(&csv).unwrap());
    assert_eq!(exported.len(), 24);
    let targets =
        parse_joint_targets(&std::fs::read_to_string(&module).unwrap(), "plan.mod").unwrap();
    assert_eq!(targets.len(), 24);
    for (t, q) in targets.iter().zip(&exported) {
        assert!(
            t.joints_deg
                .iter()
                .zip(q)
                .all(|(a, b)| (a - b).abs() <= 5e-7),
            "{}",
            t.name
        );
    }

    // The plan a run generates is the exported one, and a run from the export measures it.
    let (generated, from_csv) = (dir.path().join("gen.mcap"), dir.path().join("csv.mcap"));
    let runs: [&[&str]; 2] = [
        &[
            "--sim",
            "--points",
            "24",
            "--output",
            generated.to_str().unwrap(),
        ],
        &[
            "--sim",
            "--points",
            "24",
            "--poses",
            csv.to_str().unwrap(),
            "--output",
            from_csv.to_str().unwrap(),
        ],
    ];
    for args in runs {
        let out = acquire(args);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    // The plan's predicted robot time is the simulated cell's (the bench measures it
    // within a few percent over 2000 poses; 24 poses on a loaded machine are looser).
    let text = std::fs::read_to_string(&csv).unwrap();
    let predicted: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("# predicted robot time "))
        .and_then(|l| l.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect("the export shows the predicted robot time");
    let spent = log(&generated, false)
        .diagnostics
        .unwrap()
        .cell_time
        .unwrap()
        .total_s;
    assert!(
        (spent / 60.0 / predicted - 1.0).abs() < 0.35,
        "predicted {predicted} min, the run took {spent} s"
    );
    for file in [&generated, &from_csv] {
        let contents = log(file, false);
        let run = contents.run.expect("a /run record");
        assert_eq!(run.poses_deg, exported, "{}: the plan", file.display());
        let mut measured: Vec<usize> = contents.points.iter().map(|p| p.pose_index).collect();
        measured.sort_unstable();
        assert_eq!(measured, (0..24).collect::<Vec<_>>(), "{}", file.display());
    }
}

#[test]
fn a_plan_export_with_a_bad_name_or_no_points_is_refused() {
    let out = acquire(&["plan", "--sim", "--points", "5", "--export", "plan.txt"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains(".csv or .mod"), "{}", stderr(&out));
    let out = acquire(&["plan", "--sim", "--points", "0", "--export", "plan.csv"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--points"), "{}", stderr(&out));
}

/// Without `--points`, the plan has the configuration's `[plan] points` poses (what the
/// service runs); with neither, the message names both.
#[test]
fn a_plan_takes_its_point_count_from_the_configuration() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("seven.toml");
    let sim = cablecal_daemon::acquire::config::SIM;
    std::fs::write(&config, sim.replace("[plan]", "[plan]\npoints = 7")).unwrap();
    let csv = dir.path().join("plan.csv");
    let out = acquire(&[
        "plan",
        "--sim",
        "--config",
        config.to_str().unwrap(),
        "--export",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(csv_poses(&std::fs::read_to_string(&csv).unwrap()).len(), 7);
    let other = dir.path().join("other.csv");
    let out = acquire(&["plan", "--sim", "--export", other.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("--points") && stderr(&out).contains("[plan] points"),
        "{}",
        stderr(&out)
    );
}

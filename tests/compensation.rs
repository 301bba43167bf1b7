//! `calibrate compensate` on the simulated cell, where the truth is known: the true robot
//! at the corrected joints puts the tool point where the nominal model meant it to be,
//! to within the calibration's own accuracy; and the RAPID module it writes reads back.

use crate::common::{calibrate, robot_file, stderr};
use cablecal_core::calib::pipeline::{Settings, calibrate as run_calibration};
use cablecal_core::calib::synth::{SynthSpec, synthesize};
use cablecal_core::compensate::Compensator;
use cablecal_core::compensate::document::CompensationReport;
use cablecal_core::report::Report;
use cablecal_export::rapid::parse_joint_targets;
use cablecal_model::kinematics::{flange_pose, links_of};
use cablecal_model::rng::Rng;
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
use nalgebra::{Rotation3, Vector3};

/// The rotation about the base z axis and the shift along it that take the true base frame
/// to the calibration's: the part of the arm's placement a cable cannot see (the anchor
/// absorbs it), read off the true and the estimated anchor.
fn unseen_placement(
    true_anchor: &Vector3<f64>,
    est_anchor: &Vector3<f64>,
) -> (Rotation3<f64>, f64) {
    let angle = est_anchor.y.atan2(est_anchor.x) - true_anchor.y.atan2(true_anchor.x);
    (
        Rotation3::from_axis_angle(&Vector3::z_axis(), angle),
        est_anchor.z - true_anchor.z,
    )
}

#[test]
fn the_true_arm_at_the_compensated_joints_goes_where_the_nominal_model_meant() {
    // Three simulated cells (noise and poses from three seeds), each with its own targets.
    for seed in [21, 22, 23] {
        compensated_cell(seed, false);
    }
}

/// The documented workflow with its defaults: the robot file holds the cell's guess of the
/// cable point (as a daemon log gives it), not the truth; `--output` records the
/// controller's table, which `compensate` takes as the nominal, and no `--tool` is given.
#[test]
fn the_default_workflow_compensates_the_cable_point_it_measured() {
    for seed in [31, 32, 33] {
        compensated_cell(seed, true);
    }
}

/// Calibrates a simulated cell of `seed` and checks the true arm at 1000 compensated
/// targets. `default_path`: the configured cable point is a guess ([0, 0, 30] against the
/// true [1.5, -2, 35]) and the compensation runs as `compensate` does with no options;
/// else the configured point is the true one and the compensator is given both files.
fn compensated_cell(seed: u64, default_path: bool) {
    let mut nominal = RobotFile::parse(IRB120_NOMINAL, "nominal").unwrap();
    let truth = RobotFile::parse(IRB120_TABLE4, "table4").unwrap();
    let true_tool = [1.5, -2.0, 35.0];
    nominal.cable.tool_mm = if default_path {
        [0.0, 0.0, 30.0]
    } else {
        true_tool
    };
    let spec = SynthSpec {
        points: 2000,
        tool: true_tool,
        length_noise_mm: 0.01,
        joint_noise_deg: 0.001,
        seed,
        ..SynthSpec::default()
    };
    let cal = run_calibration(
        &nominal,
        &synthesize(&truth, &nominal, &spec),
        &Settings::default(),
    )
    .unwrap();
    let run = &cal.folds[0].runs[0];
    let test_rmse = run.after.test.unwrap().rmse;
    let calibrated = cal.layout.robot_file(&run.x, &nominal, "calibrated");
    let comp = if default_path {
        let controller = calibrated.controller_robot().expect("--output records it");
        assert_eq!(
            controller.cable.tool_mm, [0.0; 3],
            "the table means the flange"
        );
        Compensator::of_calibration(&controller, &calibrated, None, 0.0)
    } else {
        Compensator::of_robots(&nominal, &calibrated, 0.0)
    };
    let (turn, lift) = unseen_placement(&Vector3::from(spec.anchor), &cal.layout.anchor(&run.x));
    let true_links = links_of(&truth);
    // The point the targets mean, in the nominal flange (the calibrated cable point on the
    // default path), and where the true arm has the cable point.
    let (meant, tool) = (comp.nominal_tool, Vector3::from(true_tool));

    let mut rng = Rng::new(seed + 100);
    let (mut sq, mut worst, mut sq_before) = (0.0, 0.0f64, 0.0);
    let n = 1000;
    for _ in 0..n {
        let q0: Vec<f64> = comp
            .limits
            .iter()
            .map(|(lo, hi)| rng.range(0.8 * lo, 0.8 * hi))
            .collect();
        let out = comp.compensate(&q0);
        let intended = flange_pose(&comp.nominal, &q0).transform(&meant);
        let reach =
            |q: &[f64]| turn * flange_pose(&true_links, q).transform(&tool) + Vector3::z() * lift;
        let miss = (reach(&out.q) - intended).norm();
        sq += miss * miss;
        worst = worst.max(miss);
        sq_before += (reach(&q0) - intended).norm_squared();
    }
    let (rms, before) = ((sq / n as f64).sqrt(), (sq_before / n as f64).sqrt());
    eprintln!(
        "seed {seed} (default path {default_path}): compensated: RMS {rms:.4} mm, MAX {worst:.4} mm over {n} targets (uncompensated RMS {before:.2} mm); calibration test RMSE {test_rmse:.4} mm"
    );
    // Every target, not only on average, within 3x the calibration's own test RMSE.
    assert!(
        worst <= 3.0 * test_rmse,
        "MAX {worst} mm against a test RMSE of {test_rmse} mm"
    );
    assert!(
        rms <= test_rmse,
        "RMS {rms} mm against a test RMSE of {test_rmse} mm"
    );
    assert!(before > 100.0 * rms, "the uncompensated error {before} mm");
}

#[test]
fn compensate_writes_a_rapid_module_that_reads_back_and_refuses_bad_targets() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let out = calibrate(&[
        "--synthetic",
        "400",
        "--json",
        "--output",
        &path("cal.toml"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let module = "MODULE Cell\n  ! taught\n  CONST jointtarget home:=[[0,0,0,0,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\n  CONST jointtarget p2:=[[20,-10,15,5,45,-30],[9E9,9E9,9E9,9E9,9E9,9E9]];\nENDMODULE\n";
    std::fs::write(path("Cell.mod"), module).unwrap();
    let out = calibrate(&[
        "compensate",
        "--robot",
        &path("cal.toml"),
        &path("Cell.mod"),
        "--rapid",
        &path("CellFixed.mod"),
        "--csv",
        &path("fixed.csv"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("cannot see") || stderr(&out).contains("absorbed by the anchor"));
    let fixed = std::fs::read_to_string(path("CellFixed.mod")).unwrap();
    assert!(fixed.starts_with("MODULE CellFixed\n"), "{fixed}");
    let targets = parse_joint_targets(&fixed, "CellFixed.mod").unwrap();
    let names: Vec<&str> = targets.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["home", "p2"]);
    // The module holds the corrected joints of the CSV (to RAPID's micro-degree).
    let csv = std::fs::read_to_string(path("fixed.csv")).unwrap();
    for (line, t) in csv.lines().skip(1).zip(&targets) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields[0], t.name.as_str());
        assert_eq!(fields.last(), Some(&t.name.as_str()));
        for (k, q) in t.joints_deg.iter().enumerate() {
            let from_csv: f64 = fields[1 + k].parse().unwrap();
            assert!(
                (from_csv - q).abs() <= 5e-7,
                "{}: {from_csv} vs {q}",
                t.name
            );
        }
        assert_eq!(t.external, [9e9; 6]);
    }

    // The calibrated file records the controller's table (here Table I): the default
    // nominal is that table, the same as naming the nominal file.
    let given = calibrate(&[
        "compensate",
        "--robot",
        &path("cal.toml"),
        "--nominal",
        &robot_file("irb120.toml"),
        &path("Cell.mod"),
    ]);
    assert!(given.status.success(), "{}", stderr(&given));
    assert_eq!(String::from_utf8_lossy(&given.stdout), csv);

    std::fs::write(
        path("far.csv"),
        "name,q1,q2,q3,q4,q5,q6\nfar,0,0,0,0,130,0\n",
    )
    .unwrap();
    let out = calibrate(&["compensate", "--robot", &path("cal.toml"), &path("far.csv")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("target far: joint 5 = 130 deg is outside its limits"),
        "{}",
        stderr(&out)
    );
    std::fs::write(
        path("bad.mod"),
        "MODULE m\nCONST jointtarget x:=[[1,2,3],[9E9]];\nENDMODULE\n",
    )
    .unwrap();
    let out = calibrate(&["compensate", "--robot", &path("cal.toml"), &path("bad.mod")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("bad.mod:2: x has 3 robot and 1 external axes"),
        "{}",
        stderr(&out)
    );
}

/// A calibrated arm other than the IRB 120 is compensated against its own controller's
/// table (recorded by `calibrate --output`), not against the built-in IRB 120.
#[test]
fn a_calibrated_ur10_is_compensated_against_its_own_nominal_table() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let ur10 = &robot_file("ur10.toml");
    let out = calibrate(&[
        "--robot",
        ur10,
        "--synthetic",
        "300",
        "--json",
        "--output",
        &path("ur.toml"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::write(
        path("t.csv"),
        "name,q1,q2,q3,q4,q5,q6\na,10,-80,70,-60,-90,20\n",
    )
    .unwrap();
    let (robot, targets) = (path("ur.toml"), path("t.csv"));
    let run = |extra: &[&str]| {
        let mut args = vec!["compensate", "--robot", &robot];
        args.extend(extra);
        args.push(&targets);
        let out = calibrate(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let default = run(&[]);
    assert_eq!(default, run(&["--nominal", ur10]));
    assert_ne!(default, run(&["--nominal", &robot_file("irb120.toml")]));
}

/// The documented workflow end to end, with no option anywhere: `acquire --sim` records the
/// built-in cell (truth: Table IV, the cable point [1.5, -2, 35] and the anchor of
/// `config/sim.toml`), `calibrate --output` writes the robot file, and `compensate` with no
/// option corrects random targets. The true arm at the corrected joints puts its cable point
/// where the nominal model meant the calibrated point, in the placement a cable can see.
#[test]
fn the_documented_workflow_with_no_options_compensates_the_simulated_cell() {
    let runs: Vec<std::thread::JoinHandle<()>> = (1..=3)
        .map(|seed| std::thread::spawn(move || documented_workflow(seed)))
        .collect();
    for r in runs {
        r.join().expect("every seed passes");
    }
}

/// The simulated cell of `config/sim.toml` with its plan and noise seeds set to `seed`
/// (and a faster clock), written to `dir`.
fn sim_config_with_seed(dir: &std::path::Path, seed: u64) -> String {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml"),
    )
    .unwrap();
    let text = text
        .replace("\nseed = 1\n", &format!("\nseed = {seed}\n"))
        .replace("\ntime_scale = 80\n", "\ntime_scale = 300\n");
    assert_eq!(text.matches(&format!("\nseed = {seed}\n")).count(), 2);
    let path = dir.join("sim.toml");
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// The median position correction of the compensation CSV `csv`, mm.
fn median_correction(csv: &str) -> f64 {
    let mut r = csv::Reader::from_reader(csv.as_bytes());
    let column = r
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "correction_mm");
    let column = column.expect("a correction_mm column");
    let mut v: Vec<f64> = r
        .records()
        .map(|x| x.unwrap()[column].parse().unwrap())
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn documented_workflow(seed: u64) {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let config = sim_config_with_seed(dir.path(), seed);
    let run = std::process::Command::new(crate::common::bin("acquire"))
        .args([
            "--sim",
            "--config",
            &config,
            "--points",
            "300",
            "--no-progress",
            "--output",
            &path("cell.mcap"),
        ])
        .output()
        .expect("acquire runs");
    assert!(run.status.success(), "{}", stderr(&run));
    let out = calibrate(&[&path("cell.mcap"), "--json", "--output", &path("cal.toml")]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: Report = serde_json::from_slice(&out.stdout).unwrap();
    let test_rmse = doc.results[0].after.test.expect("a test set").rmse;
    let calibrated = RobotFile::load(std::path::Path::new(&path("cal.toml"))).unwrap();
    let nominal = calibrated
        .controller_robot()
        .expect("--output records the table");
    let mut rng = Rng::new(5);
    let mut csv = String::from("name,q1,q2,q3,q4,q5,q6\n");
    let targets: Vec<Vec<f64>> = (0..100)
        .map(|_| {
            let q: Vec<f64> = nominal
                .joints
                .iter()
                .map(|j| rng.range(0.8 * j.min_deg, 0.8 * j.max_deg))
                .collect();
            let row: Vec<String> = q.iter().map(|v| format!("{v:.6}")).collect();
            csv.push_str(&format!("t{},{}\n", csv.lines().count(), row.join(",")));
            q
        })
        .collect();
    std::fs::write(path("targets.csv"), csv).unwrap();
    let out = calibrate(&[
        "compensate",
        "--robot",
        &path("cal.toml"),
        &path("targets.csv"),
        "--csv",
        &path("fixed.csv"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let fixed = std::fs::read_to_string(path("fixed.csv")).unwrap();
    let truth = RobotFile::parse(IRB120_TABLE4, "table4").unwrap();
    let (true_links, nominal_links) = (links_of(&truth), links_of(&nominal));
    let true_tool = Vector3::new(1.5, -2.0, 35.0);
    let meant = Vector3::from(calibrated.cable.tool_mm);
    let est_anchor = Vector3::from(calibrated.cable.anchor_mm.expect("a cable anchor"));
    let (turn, lift) = unseen_placement(&Vector3::new(420.0, -380.0, 12.0), &est_anchor);
    let mut worst = 0.0f64;
    for (line, q0) in fixed.lines().skip(1).zip(&targets) {
        let fields: Vec<&str> = line.split(',').collect();
        let q: Vec<f64> = fields[1..7]
            .iter()
            .map(|v| v.parse::<f64>().unwrap().to_radians())
            .collect();
        let q0: Vec<f64> = q0.iter().map(|v| v.to_radians()).collect();
        let intended = flange_pose(&nominal_links, &q0).transform(&meant);
        let reached =
            turn * flange_pose(&true_links, &q).transform(&true_tool) + Vector3::z() * lift;
        worst = worst.max((reached - intended).norm());
    }
    // Naming the calibrated point gives the same corrections.
    let [x, y, z] = calibrated.cable.tool_mm;
    let tool = format!("{x},{y},{z}");
    let out = calibrate(&[
        "compensate",
        "--robot",
        &path("cal.toml"),
        &path("targets.csv"),
        "--tool",
        &tool,
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let named: CompensationReport = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(named.setting.tool_source, "--tool");
    assert_eq!(named.setting.nominal_source, "recorded");
    assert_eq!(named.summary.targets, 100);
    assert_eq!(named.summary.unmet, 0, "every target is met");
    let (default, named) = (
        median_correction(&fixed),
        named.summary.correction_median_mm,
    );
    eprintln!(
        "default workflow, seed {seed}: worst miss {worst:.4} mm, test RMSE {test_rmse:.4} mm; median correction {default:.3} mm, with --tool {named:.3} mm"
    );
    assert!(
        worst <= 3.0 * test_rmse,
        "seed {seed}: worst miss {worst} mm, test RMSE {test_rmse} mm"
    );
    assert!(
        (default / named - 1.0).abs() <= 0.05,
        "seed {seed}: {default} against {named}"
    );
}

/// The review's reproductions (reliability-2026-12 items 2, 16, 17, 25): target and robot
/// names cannot inject code, names RAPID cannot take are made into names and mapped in the
/// CSV, case twins are refused, ordinary RobotStudio modules are read, and targets the
/// correction cannot meet are marked or left out.
#[test]
fn compensate_writes_only_numbers_and_identifiers_into_rapid() {
    use cablecal_export::rapid::check_module;
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let out = calibrate(&["--synthetic", "300", "--output", &path("cal.toml")]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut w = csv::Writer::from_path(path("t.csv")).unwrap();
    w.write_record(["name", "q1", "q2", "q3", "q4", "q5", "q6"])
        .unwrap();
    w.write_record(["home", "0", "0", "0", "0", "30", "0"])
        .unwrap();
    let evil = "x:=[[0,0,0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\n  PROC main()\n    MoveAbsJ [[0,-90,0,0,0,0],[9E9,9E9,9E9,9E9,9E9,9E9]]\\NoEOffs, v5000, z200, tool0;\n  ENDPROC\n  CONST jointtarget y";
    w.write_record([evil, "20", "10", "10", "0", "30", "0"])
        .unwrap();
    w.write_record(["p 2", "10", "10", "10", "0", "30", "0"])
        .unwrap();
    w.flush().unwrap();
    let cal = path("cal.toml");
    let compensate = |extra: &[&str]| {
        let mut args = vec!["compensate", "--robot", cal.as_str()];
        args.extend_from_slice(extra);
        calibrate(&args)
    };
    let out = compensate(&[
        &path("t.csv"),
        "--rapid",
        &path("out.mod"),
        "--csv",
        &path("c.csv"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("not RAPID names"), "{}", stderr(&out));
    let module = std::fs::read_to_string(path("out.mod")).unwrap();
    check_module(&module).unwrap_or_else(|e| panic!("{e}\n{module}"));
    assert!(!module.contains("PROC"), "{module}");
    let targets = parse_joint_targets(&module, "out.mod").unwrap();
    let mut map = csv::Reader::from_path(path("c.csv")).unwrap();
    let column = map
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "rapid_name");
    let column = column.expect("a rapid_name column");
    let rapid: Vec<String> = map
        .records()
        .map(|r| r.unwrap()[column].to_string())
        .collect();
    let written: Vec<&str> = targets.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(written, rapid);
    assert_eq!((written[0], written[2]), ("home", "p_2"));

    // Case twins across modules are one RAPID name: refused, naming the target.
    let decl = |name: &str| {
        format!(
            "MODULE M\nCONST jointtarget {name}:=[[0,0,0,0,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\nENDMODULE\n"
        )
    };
    std::fs::write(path("a.mod"), decl("home")).unwrap();
    std::fs::write(path("b.mod"), decl("Home")).unwrap();
    let out = compensate(&[&path("a.mod"), &path("b.mod")]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("Home is named twice"),
        "{}",
        stderr(&out)
    );

    // A RobotStudio module: ISO 8859-1, a VAR without a value, LOCAL and TASK.
    let mut latin1 = b"MODULE Cell\n! Greifer \xf6ffnen\nVAR jointtarget now;\n".to_vec();
    latin1.extend_from_slice(
        b"LOCAL PERS jointtarget p:=[[10,10,10,0,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\nENDMODULE\n",
    );
    std::fs::write(path("Cell.mod"), latin1).unwrap();
    let out = compensate(&[&path("Cell.mod"), "--rapid", &path("CellFixed.mod")]);
    assert!(out.status.success(), "{}", stderr(&out));
    check_module(&std::fs::read_to_string(path("CellFixed.mod")).unwrap()).unwrap();

    // A target that cannot be met is marked, or with --skip-unmet left out.
    let far = ["--tool", "1e308,0,0", &path("Cell.mod")];
    let out = compensate(&[&far[..], &["--rapid", &path("unmet.mod")]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("p: not met"), "{}", stderr(&out));
    let unmet = std::fs::read_to_string(path("unmet.mod")).unwrap();
    assert!(unmet.contains("! p: NOT MET"), "{unmet}");
    check_module(&unmet).unwrap();
    let out = compensate(&[&far[..], &["--rapid", &path("skip.mod"), "--skip-unmet"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let skipped = std::fs::read_to_string(path("skip.mod")).unwrap();
    assert!(!skipped.contains("jointtarget p"), "{skipped}");

    // A robot name with a line break is refused where the robot file is read.
    let text = std::fs::read_to_string(path("cal.toml")).unwrap();
    let named = text.replacen("name = \"", "name = \"Cell A\\n  PROC main()\\n", 1);
    assert_ne!(named, text);
    std::fs::write(path("evil.toml"), named).unwrap();
    let out = calibrate(&[
        "compensate",
        "--robot",
        &path("evil.toml"),
        &path("Cell.mod"),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("evil.toml"), "{}", stderr(&out));
}

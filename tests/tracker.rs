//! Tracker calibrations (`point`, `pose`) on synthetic cells: a true arm, a hidden tracker
//! setup per session and a hidden target on the flange, recovered from the nominal arm.

use cablecal_core::calib::method::Method;
use cablecal_core::calib::model_selection::Terms;
use cablecal_core::calib::params::Measurement;
use cablecal_core::calib::pipeline::{Calibration, PriorChoice, Settings, calibrate};
use cablecal_core::calib::prior::PriorSettings;
use cablecal_core::calib::residual::MeasurementModel;
use cablecal_core::calib::rotation::small_turn;
use cablecal_core::calib::split::Split;
use cablecal_core::calib::synth::{SynthSpec, TrackerSynth, perturbed, synthesize};
use cablecal_core::report::Report;
use cablecal_core::report::document::{BeforeAfter, MethodResult, ThreeWay};
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};

fn irb120() -> (RobotFile, RobotFile) {
    (
        RobotFile::parse(IRB120_NOMINAL, "nominal").unwrap(),
        RobotFile::parse(IRB120_TABLE4, "table4").unwrap(),
    )
}

fn ur10() -> (RobotFile, RobotFile) {
    let text = std::fs::read_to_string("config/robots/ur10.toml").unwrap();
    let nominal = RobotFile::parse(&text, "config/robots/ur10.toml").unwrap();
    let truth = perturbed(&nominal, 5);
    (nominal, truth)
}

fn tracker_spec(m: Measurement, points: usize, noise: (f64, f64), seed: u64) -> SynthSpec {
    SynthSpec {
        points,
        tool: [30.0, -20.0, 95.0],
        seed,
        tracker: Some(TrackerSynth {
            position_noise_mm: noise.0,
            orientation_noise_deg: noise.1,
            ..TrackerSynth::standard(m, 2)
        }),
        ..SynthSpec::default()
    }
}

fn run(nominal: &RobotFile, truth: &RobotFile, spec: &SynthSpec) -> Calibration {
    let data = synthesize(truth, nominal, spec);
    let settings = Settings {
        measurement: spec.tracker.as_ref().unwrap().measurement,
        ..Settings::default()
    };
    calibrate(nominal, &data, &settings).unwrap()
}

#[test]
fn exact_tracker_readings_are_fitted_exactly() {
    for (name, (nominal, truth)) in [("irb120", irb120()), ("ur10", ur10())] {
        for m in [Measurement::Point, Measurement::Pose] {
            let cal = run(&nominal, &truth, &tracker_spec(m, 300, (0.0, 0.0), 11));
            let fold = &cal.folds[0];
            let run = &fold.runs[0];
            let test = run.after.test.unwrap();
            let before = fold.before.test.unwrap();
            eprintln!(
                "{name} {m:?}: before {:.4} mm, after {:.3e} mm",
                before.rmse, test.rmse
            );
            assert!(test.rmse < 1e-6, "{name} {m:?}: test RMSE {} mm", test.rmse);
            if m == Measurement::Pose {
                let o = run.after.orientation.unwrap().1.unwrap();
                eprintln!("  orientation after {:.3e} deg", o.rmse);
                assert!(o.rmse < 1e-6, "{name}: orientation {} deg", o.rmse);
            }
            // Every identifiable combination is recovered: fresh poses over the whole
            // joint ranges, read by the same hidden tracker, are predicted exactly.
            let fresh = synthesize(
                &truth,
                &nominal,
                &SynthSpec {
                    seed: 99,
                    range_fraction: 1.0,
                    ..tracker_spec(m, 200, (0.0, 0.0), 11)
                },
            );
            let model = MeasurementModel::new(&cal.layout, &fresh.points);
            let worst = model
                .residual_vec(&run.x)
                .iter()
                .fold(0.0f64, |w, r| w.max(r.abs()));
            assert!(worst < 1e-5, "{name} {m:?}: fresh poses off by {worst}");
        }
    }
}

/// A joint transmission error that repeats several times a turn is recovered by
/// `+harmonic:N`: the perturbed UR10 gets harmonics 2 to 5 on its shoulder joints, and the
/// exact pose readings are fitted exactly and fresh poses predicted, where the first
/// harmonic alone leaves an error.
#[test]
fn higher_joint_harmonics_are_recovered_by_the_model_of_their_order() {
    let (nominal, mut truth) = ur10();
    truth.joints[0].harmonics_deg = vec![[0.01, -0.02], [0.0, 0.015], [0.02, 0.0], [-0.01, 0.01]];
    truth.joints[1].harmonics_deg = vec![[-0.015, 0.0], [0.01, 0.01], [0.0, -0.02], [0.005, 0.0]];
    let spec = tracker_spec(Measurement::Pose, 400, (0.0, 0.0), 13);
    let data = synthesize(&truth, &nominal, &spec);
    let fit = |order: u8| {
        let settings = Settings {
            measurement: Measurement::Pose,
            terms: Some(Terms {
                compliance: false,
                harmonic: order,
            }),
            ..Settings::default()
        };
        calibrate(&nominal, &data, &settings).unwrap()
    };
    let first = fit(1).folds[0].runs[0].after.test.unwrap().rmse;
    let cal = fit(5);
    let run = &cal.folds[0].runs[0];
    let test = run.after.test.unwrap().rmse;
    eprintln!("harmonic:1 {first:.3e} mm, harmonic:5 {test:.3e} mm");
    assert!(first > 0.05, "the first harmonic alone fits it: {first} mm");
    assert!(test < 1e-6, "harmonic:5 leaves {test} mm");
    let fresh = synthesize(
        &truth,
        &nominal,
        &SynthSpec {
            seed: 98,
            ..tracker_spec(Measurement::Pose, 200, (0.0, 0.0), 13)
        },
    );
    let worst = MeasurementModel::new(&cal.layout, &fresh.points)
        .residual_vec(&run.x)
        .iter()
        .fold(0.0f64, |w, r| w.max(r.abs()));
    assert!(worst < 1e-5, "fresh poses off by {worst}");
    // The calibrated robot file carries the amplitudes, in degrees.
    let robot = cal.layout.robot_file(&run.x, &nominal, "fit");
    let got = robot.joints[1].harmonics_deg[2];
    assert!((got[1] + 0.02).abs() < 1e-6, "joint 2, order 4: {got:?}");
    assert_eq!(robot.joints[1].harmonics_deg.len(), 4);
}

/// A calibrated robot file with higher harmonics, given back as the nominal of a cable
/// calibration (whose model fits no harmonics), keeps them: its exact lengths are fitted
/// by the anchor and offset alone.
#[test]
fn the_higher_harmonics_of_a_robot_file_are_kept_when_it_is_the_nominal() {
    let (mut robot, _) = irb120();
    robot.joints[1].harmonics_deg = vec![[0.02, -0.01], [0.0, 0.03]];
    robot.joints[2].harmonics_deg = vec![[-0.03, 0.0]];
    let spec = SynthSpec {
        points: 150,
        length_noise_mm: 0.0,
        joint_noise_deg: 0.0,
        seed: 17,
        ..SynthSpec::default()
    };
    let data = synthesize(&robot, &robot, &spec);
    let cal = calibrate(&robot, &data, &Settings::default()).unwrap();
    let before = cal.folds[0].before.test.unwrap().rmse;
    assert!(
        before < 1e-6,
        "the nominal's harmonics were dropped: {before} mm"
    );
    assert_eq!(cal.layout.harmonic_order(), 3);
}

#[test]
fn a_tracker_setup_no_training_point_saw_is_refitted_for_every_method() {
    // Sequential halves of a two-setup cell: the test points are all of the second setup,
    // whose transform only they can give; every method, the RBF's learned correction
    // too, is judged after that transform is refitted on them.
    let (nominal, truth) = ur10();
    let data = synthesize(
        &truth,
        &nominal,
        &tracker_spec(Measurement::Point, 200, (0.0, 0.0), 3),
    );
    // With exact readings every candidate of the model selection scores the same to
    // rounding (2.58e-7 mm for all six priors of plain DH), so which one it takes is
    // rounding noise; the prior is given, so that the test is about the refitting.
    let settings = Settings {
        measurement: Measurement::Point,
        methods: vec![Method::Lm, Method::Rbf, Method::Ekf],
        split: Split::Sequential,
        train_fraction: 0.5,
        prior: PriorChoice::Given(Some(PriorSettings {
            sigma_mm: 10.0,
            sigma_deg: 1.0,
            ..PriorSettings::default()
        })),
        ..Settings::default()
    };
    let cal = calibrate(&nominal, &data, &settings).unwrap();
    let fold = &cal.folds[0];
    assert!(fold.test.iter().all(|&i| data.points[i].session == 1));
    assert!(fold.train.iter().all(|&i| data.points[i].session == 0));
    // Measured: 2.06 mm before; lm and ekf 2.0e-7, rbf (a learned error map of 100
    // points in six joints, not a kinematic fit) 1.87.
    let before = fold.before.test.unwrap().rmse;
    for run in &fold.runs {
        let test = run.after.test.unwrap().rmse;
        let bound = if run.method == Method::Rbf {
            before
        } else {
            1e-5
        };
        assert!(test < bound, "{}: {before} -> {test} mm", run.method.name());
    }
}

#[test]
fn noisy_tracker_readings_are_fitted_to_their_noise() {
    let (sigma_mm, sigma_deg) = (0.05, 0.005);
    for (name, (nominal, truth)) in [("irb120", irb120()), ("ur10", ur10())] {
        for (m, seed) in [(Measurement::Point, 3), (Measurement::Pose, 4)] {
            let cal = run(
                &nominal,
                &truth,
                &tracker_spec(m, 600, (sigma_mm, sigma_deg), seed),
            );
            let run = &cal.folds[0].runs[0];
            // The 3-D size of per-axis noise of sigma is sigma times the square root of 3.
            let floor = sigma_mm * 3f64.sqrt();
            let test = run.after.test.unwrap().rmse;
            eprintln!("{name} {m:?}: test {test:.4} mm, noise {floor:.4} mm");
            assert!(
                test < 1.5 * floor,
                "{name} {m:?}: {test} mm against {floor}"
            );
            if m == Measurement::Pose {
                let o = run.after.orientation.unwrap().1.unwrap().rmse;
                let floor = sigma_deg * 3f64.sqrt();
                eprintln!("  orientation {o:.5} deg, noise {floor:.5} deg");
                assert!(o < 1.5 * floor, "{name}: {o} deg against {floor}");
            }
        }
    }
}

const UR10: &str = "config/robots/ur10.toml";
const MAPPING: &str = "config/mappings/ipa-ur10-tracker.toml";
const SERIES_B: &str = "fixtures/ipa-ur10-tracker/measurements_joint_configurations.csv";

/// The `--json` document of a run, read as the contract's types.
fn json_of(args: &[&str]) -> Report {
    let out = crate::common::calibrate(args);
    assert!(out.status.success(), "{}", crate::common::stderr(&out));
    serde_json::from_slice(&out.stdout).expect("the JSON contract's document")
}

/// The test figure of a before-or-after, which a split with a test set has.
fn test_rmse(t: &ThreeWay) -> f64 {
    t.test.as_ref().expect("a test set").rmse
}

/// A method's position metrics, which a tracker's result has.
fn position(r: &MethodResult) -> &BeforeAfter<ThreeWay> {
    r.position.as_ref().expect("tracker position metrics")
}

/// A method's orientation metrics, which a pose result has.
fn orientation(r: &MethodResult) -> &BeforeAfter<ThreeWay> {
    r.orientation.as_ref().expect("pose orientation metrics")
}

#[test]
fn the_ur10_tracker_series_calibrates_as_a_pose_and_as_points() {
    let pose = json_of(&["--robot", UR10, "--mapping", MAPPING, SERIES_B, "--json"]);
    assert_eq!(pose.measurement, "pose");
    let r = &pose.results[0];
    let (b, a) = (
        test_rmse(&position(r).before),
        test_rmse(&position(r).after),
    );
    eprintln!("pose: position {b:.3} -> {a:.3} mm");
    // The nominal arm is about a millimetre off; the calibrated one well under half that.
    assert!(b > 0.9 && a < 0.5, "{b} -> {a}");
    assert_eq!(
        position(r).after.test,
        r.after.test,
        "for a tracker `after` is the position"
    );
    assert!(test_rmse(&orientation(r).after) < test_rmse(&orientation(r).before));
    // The second round of the selection: harmonics of orders 2 to 4 at the chosen prior,
    // scored beside the first round's 18 candidates; nothing beyond order 4.
    let sel = &pose.selection;
    let models: Vec<&str> = sel.candidates.iter().map(|c| c.model.as_str()).collect();
    assert_eq!(models.len(), 18 + 3, "{models:?}");
    for (m, order) in models[18..].iter().zip(["2", "3", "4"]) {
        assert!(m.ends_with(&format!("+harmonic:{order}")), "{models:?}");
    }
    assert!(models.iter().all(|m| !m.contains(":5")), "{models:?}");
    assert!(
        sel.candidates[18..]
            .iter()
            .all(|c| c.prior == sel.chosen.prior),
        "{sel:?}"
    );
    assert!(models.contains(&sel.chosen.model.as_str()));
    let point = json_of(&[
        "--robot",
        UR10,
        "--mapping",
        MAPPING,
        SERIES_B,
        "--json",
        "--measurement",
        "point",
    ]);
    assert_eq!(point.measurement, "point");
    assert!(point.results[0].orientation.is_none());
    let sigma = point.results[0].parameters.sigma.as_ref().expect("sigmas");
    assert!(
        sigma.contains_key("setup_s0_x_mm") && sigma.contains_key("target_x_mm"),
        "{sigma:?}"
    );
}

#[test]
fn tracker_inputs_with_holes_or_without_a_mapping_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(SERIES_B).unwrap();
    let mut lines: Vec<String> = text.lines().take(40).map(str::to_string).collect();
    // Empty the x of the 5th data row (line 6 of the file).
    let mut cells: Vec<&str> = lines[5].split(';').collect();
    cells[14] = "";
    lines[5] = cells.join(";");
    let holed = dir.path().join("holed.csv");
    std::fs::write(&holed, lines.join("\n")).unwrap();
    let holed = holed.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--robot", UR10, "--mapping", MAPPING, holed],
            "holed.csv:6 (column measurement_x)",
        ),
        (
            vec!["--robot", UR10, "--measurement", "pose", SERIES_B],
            "needs --mapping",
        ),
        (
            vec![
                "--robot",
                UR10,
                "--mapping",
                "config/robots/ur10.toml",
                SERIES_B,
            ],
            "ur10.toml",
        ),
    ] {
        let out = crate::common::calibrate(&args);
        let err = crate::common::stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn synthetic_tracker_cells_from_the_command_line() {
    for (m, model, bound) in [
        // Standard DH holds d3 and d4 of the UR10's parallel axes 2-4 (they act as d2 at
        // the nominal), so the perturbed twists of those axes (seed 42) leave a floor of
        // 1.2e-6 mm; the Hayati model, made for parallel axes, fits the same cell to 5e-13.
        ("point", "dh", 1e-5),
        ("pose", "dh", 1e-5),
        ("point", "hayati", 1e-9),
        ("pose", "hayati", 1e-9),
    ] {
        let j = json_of(&[
            "--synthetic",
            "300",
            "--measurement",
            m,
            "--robot",
            UR10,
            "--model",
            model,
            "--noise-mm",
            "0",
            "--joint-noise-deg",
            "0",
            "--noise-deg",
            "0",
            "--json",
        ]);
        let result = &j.results[0];
        let test = test_rmse(&position(result).after);
        assert!(test < bound, "{m} {model}: {test}");
        if m == "pose" {
            let deg = test_rmse(&orientation(result).after);
            assert!(deg < 1e-6, "{m} {model}: {deg} deg");
        }
    }
}

/// The largest entry of `a - b` for two 3x3 rotations given as rows and a matrix.
fn rotation_gap(rows: &[[f64; 3]; 3], r: &nalgebra::Matrix3<f64>) -> f64 {
    (0..9)
        .map(|k| (rows[k / 3][k % 3] - r[(k / 3, k % 3)]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_tracker_cell_is_reported_as_the_tracker_sees_it() {
    // The hidden cell of `--synthetic` (TrackerSynth::standard, one setup, target
    // [30, -20, 95] mm turned by (12, -30, 95) deg). The setup and the target also absorb
    // the perturbed arm's d1, theta1 and d6, a6, alpha6, theta6 (0.5 mm / 0.05 deg
    // each), hence the tolerances; a transposed rotation or a sign would miss by metres.
    let args = [
        "--synthetic",
        "300",
        "--measurement",
        "pose",
        "--robot",
        UR10,
        "--model",
        "hayati",
    ];
    let mut with_json = args.to_vec();
    with_json.push("--json");
    let doc = json_of(&with_json);
    let p = &doc.results[0].parameters;
    let turn = |a: [f64; 3]| small_turn(a[0].to_radians(), a[1].to_radians(), a[2].to_radians()).0;
    let setups = p.setups.as_ref().expect("tracker setups");
    assert_eq!(setups.len(), 1, "{p:?}");
    let setup = setups.values().next().unwrap();
    assert!(
        rotation_gap(&setup.rotation, &turn([-90.0, 20.0, 175.0])) < 0.01,
        "{setup:?}"
    );
    for (k, want) in [-200.0, -3100.0, 150.0].into_iter().enumerate() {
        assert!((setup.translation_mm[k] - want).abs() < 3.0, "{setup:?}");
    }
    let target = p.target_mm.expect("a target");
    for (k, want) in [30.0, -20.0, 95.0].into_iter().enumerate() {
        assert!((target[k] - want).abs() < 3.0, "{p:?}");
    }
    let target_rotation = p.target_rotation.expect("a pose's target rotation");
    assert!(rotation_gap(&target_rotation, &turn([12.0, -30.0, 95.0])) < 0.01);
    assert!(p.p0_mm.is_none() && p.offsets_mm.is_none(), "{p:?}");
    // The terminal report: the orientation table and the tracker cell, no cable.
    let out = crate::common::calibrate(&args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("Orientation on the test set (deg"), "{text}");
    assert!(text.contains("target in the flange (mm)"), "{text}");
    assert!(!text.contains("anchor P0"), "{text}");
}

#[test]
fn a_tracker_export_and_plots_have_one_entry_per_point_with_its_position_and_orientation_errors() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("points.csv");
    let j = json_of(&[
        "--synthetic",
        "120",
        "--measurement",
        "pose",
        "--robot",
        UR10,
        "--model",
        "dh",
        "--export-points",
        file.to_str().unwrap(),
        "--report",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    let svg = std::fs::read_to_string(dir.path().join("residuals.svg")).unwrap();
    assert!(svg.contains("Absolute 3-D position error per point (held-out points"));
    assert!(dir.path().join("positions.svg").exists());
    let mut r = csv::Reader::from_path(&file).unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let col = |name: &str| h.iter().position(|c| c == name).expect(name);
    for name in [
        "x_mm",
        "y_mm",
        "z_mm",
        "before_mm",
        "lm_dx_mm",
        "lm_dz_mm",
        "lm_deg",
    ] {
        col(name);
    }
    assert!(!h.contains(&"length_mm".to_string()), "{h:?}");
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 120, "one row per point");
    let v = |row: &csv::StringRecord, name: &str| row[col(name)].parse::<f64>().unwrap();
    let mut squares = (0.0, 0.0, 0usize);
    for row in rows.iter().filter(|row| &row[col("role")] == "test") {
        let d =
            (v(row, "lm_dx_mm").powi(2) + v(row, "lm_dy_mm").powi(2) + v(row, "lm_dz_mm").powi(2))
                .sqrt();
        assert!((d - v(row, "lm_mm")).abs() < 1e-12);
        squares.0 += d * d;
        squares.1 += v(row, "lm_deg").powi(2);
        squares.2 += 1;
    }
    // The exported errors are the ones the test metrics are made of.
    let after = &j.results[0];
    let n = squares.2 as f64;
    let (position, orientation) = (
        test_rmse(&position(after).after),
        test_rmse(&orientation(after).after),
    );
    assert!(((squares.0 / n).sqrt() - position).abs() < 1e-9 * (1.0 + position));
    assert!(((squares.1 / n).sqrt() - orientation).abs() < 1e-9 * (1.0 + orientation));
}

#[test]
fn a_later_tracker_recording_validates_with_only_its_setup_refitted() {
    // The series cut in two: the first 1000 rows calibrate, the rest (another file, so
    // another tracker setup) validate with the arm held and only their transform refitted.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(SERIES_B).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let (train, later) = (dir.path().join("train.csv"), dir.path().join("later.csv"));
    std::fs::write(&train, lines[..1001].join("\n")).unwrap();
    let mut rest = vec![lines[0]];
    rest.extend(&lines[1001..]);
    std::fs::write(&later, rest.join("\n")).unwrap();
    let (train, later) = (train.to_str().unwrap(), later.to_str().unwrap());
    let j = json_of(&[
        "--robot",
        UR10,
        "--mapping",
        MAPPING,
        train,
        "--validate",
        later,
        "--json",
    ]);
    let v = j.results[0].validation.as_ref().expect("a validation");
    assert_eq!(v.points, 495);
    let (b, a) = (v.before.rmse, v.after.rmse);
    eprintln!("validation on the later rows: {b:.3} -> {a:.3} mm");
    assert!(a < 0.6 * b, "{b} -> {a}");
}

#[test]
fn a_tracker_calibration_writes_the_arm_and_leaves_the_cable_cell_alone() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ur10_calibrated.toml");
    let out_s = out.to_str().unwrap();
    let args = [
        "--robot",
        UR10,
        "--mapping",
        MAPPING,
        SERIES_B,
        "--measurement",
        "point",
        "--output",
        out_s,
        "--json",
    ];
    let _ = json_of(&args);
    let written = RobotFile::load(&out).unwrap();
    let nominal = ur10().0;
    // No cable was measured: no anchor, tool or offsets are invented for one.
    assert_eq!(written.cable, nominal.cable);
    assert_ne!(
        written.joints[1].a_mm, nominal.joints[1].a_mm,
        "the arm is calibrated"
    );
}

#[test]
fn a_ball_bar_export_is_read_through_its_mapping_and_refused_without_it() {
    use cablecal_model::kinematics::{flange_pose, links_of};
    use nalgebra::Vector3;
    let dir = tempfile::tempdir().unwrap();
    let robot = dir.path().join("irb120-ball.toml");
    let text = IRB120_NOMINAL.replace("tool_mm = [0.0, 0.0, 0.0]", "tool_mm = [0.0, 0.0, 60.0]");
    std::fs::write(&robot, &text).unwrap();
    let nominal = RobotFile::parse(&text, "ball").unwrap();
    // Three setups, each the distance of the nominal ball from its fixed ball less the
    // mapping's 150 mm: the nominal robot explains it exactly.
    let mut csv = String::from("setup,q1,q2,q3,q4,q5,q6,deviation_mm\n");
    let mut rng = cablecal_model::rng::Rng::new(7);
    for (s, c) in [
        [380.0, 0.0, 350.0],
        [300.0, 220.0, 250.0],
        [300.0, -220.0, 450.0],
    ]
    .iter()
    .enumerate()
    {
        for _ in 0..30 {
            let q: Vec<f64> = nominal
                .joints
                .iter()
                .map(|j| rng.range(0.5 * j.min_deg, 0.5 * j.max_deg))
                .collect();
            let rad: Vec<f64> = q.iter().map(|v| v.to_radians()).collect();
            let ball =
                flange_pose(&links_of(&nominal), &rad).transform(&Vector3::new(0.0, 0.0, 60.0));
            let reading = (ball - Vector3::from(*c)).norm() - 150.0;
            let deg: Vec<String> = q.iter().map(f64::to_string).collect();
            csv.push_str(&format!("s{s},{},{reading}\n", deg.join(",")));
        }
    }
    let bar = dir.path().join("bar.csv");
    std::fs::write(&bar, csv).unwrap();
    let (robot, bar) = (robot.to_str().unwrap(), bar.to_str().unwrap());
    let mapping = "config/mappings/ball-bar.toml";
    let doc = json_of(&["--robot", robot, "--mapping", mapping, bar, "--json"]);
    assert_eq!((doc.measurement.as_str(), doc.points), ("ballbar", 90));
    assert!(
        doc.results[0].before.train.rmse < 1e-6,
        "the nominal arm is the truth"
    );
    for (args, needle) in [
        (
            vec!["--robot", robot, "--measurement", "ballbar", bar],
            "needs --mapping",
        ),
        (
            vec![
                "--robot",
                robot,
                "--mapping",
                mapping,
                "--measurement",
                "point",
                bar,
            ],
            "needs a mapping that reads",
        ),
        (
            vec!["--robot", UR10, "--mapping", mapping, SERIES_B],
            "no column \"q1\"",
        ),
    ] {
        let out = crate::common::calibrate(&args);
        let err = crate::common::stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

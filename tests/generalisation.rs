//! Calibrations judged at poses they never saw: grouped splits, the model selection, the
//! parameter uncertainty, validation on a separate recording, and the refusal of inputs
//! that would make any of it meaningless.

use crate::common::{calibrate, d1, stderr};
use cablecal_core::calib::model_selection::Terms;
use cablecal_core::calib::pipeline::{PriorChoice, Settings, calibrate_and_validate};
use cablecal_core::calib::split::Split;
use cablecal_core::calib::synth::{SynthSpec, synthesize};
use cablecal_core::report::Report;
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
use std::fs;

/// The `--json` document of a run, read as the contract's types.
fn json_of(args: &[&str]) -> Report {
    let out = calibrate(args);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).expect("stdout is the JSON contract's document")
}

/// D1 calibrated with `args` and `--json --export-points`: the JSON and the export's text.
fn d1_with_export(args: &[&str]) -> (Report, String) {
    let path = d1();
    let dir = tempfile::tempdir().unwrap();
    let points = dir.path().join("points.csv");
    let mut all = vec![path.to_str().unwrap()];
    all.extend(args);
    all.extend(["--json", "--export-points", points.to_str().unwrap()]);
    let doc = json_of(&all);
    (doc, fs::read_to_string(&points).unwrap())
}

fn refused(args: &[&str], needle: &str) {
    let out = calibrate(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "expected {needle:?} in: {err}");
}

#[test]
fn blocks_hold_out_each_wrist_cluster_and_report_pooled_figures() {
    let (doc, text) = d1_with_export(&["--split", "blocks"]);
    assert_eq!(doc.split.folds, 8, "D1 has 8 wrist blocks");
    // The per-point export: every point in every fold, each held out in exactly one.
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 8 * 120);
    let mut held: Vec<&str> = rows
        .iter()
        .filter(|r| r[4] == "test")
        .map(|r| r[1])
        .collect();
    held.sort_unstable();
    held.dedup();
    assert_eq!(held.len(), 120);
    assert!(
        text.starts_with("fold,point,session,group,role,q1,"),
        "{text:.80}"
    );
    let r = &doc.results[0];
    let pooled = &r.pooled;
    assert_eq!(pooled.folds, 8);
    let after = pooled.after.as_ref().expect("pooled after").rmse;
    let before = pooled.before.as_ref().expect("pooled before").rmse;
    assert!(after > 0.0 && after < before, "{after} vs {before}");
    assert!(pooled.folds_worse_than_before <= 8);
    // Issue 10's line for the default (xyz-anchored on D1): pooled at most 0.42 mm. Measured
    // 0.395; from the joints alone 0.474 (README, "Generalisation").
    assert_eq!(doc.position_model, "xyz-anchored");
    assert!(after <= 0.42, "pooled {after} mm");
    let repeats = r.repeats.as_ref().expect("one entry per fold");
    assert_eq!(repeats.len(), 8);
    assert!(repeats.iter().all(|rep| !rep.model.model.is_empty()));
}

/// `runs:K` holds out consecutive stretches of the recording: with D1's 8 wrist blocks and
/// 4 runs, each run is one or more neighbouring blocks, and each point is held out once.
#[test]
fn runs_hold_out_consecutive_stretches_of_the_recording() {
    let (doc, text) = d1_with_export(&["--split", "runs:4", "--prior", "10,1"]);
    assert_eq!(doc.split.folds, 4);
    assert_eq!(doc.results[0].pooled.folds, 4);
    let mut groups_of_fold: Vec<Vec<String>> = vec![Vec::new(); 4];
    let mut held = Vec::new();
    for row in text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
    {
        if row[4] == "test" {
            let fold: usize = row[0].parse().unwrap();
            if !groups_of_fold[fold].contains(&row[3].to_string()) {
                groups_of_fold[fold].push(row[3].to_string());
            }
            held.push(row[1].parse::<usize>().unwrap());
        }
    }
    held.sort_unstable();
    assert_eq!(held, (0..120).collect::<Vec<_>>());
    // Every run is a stretch of neighbouring blocks, in the recording's order.
    assert!(
        groups_of_fold.iter().all(|g| !g.is_empty()),
        "{groups_of_fold:?}"
    );
    let in_order: Vec<String> = groups_of_fold.concat();
    let blocks: Vec<String> = (0..8).map(|b| format!("file1:run{b}")).collect();
    assert_eq!(in_order, blocks, "{groups_of_fold:?}");
    refused(
        &[d1().to_str().unwrap(), "--split", "runs:9"],
        "runs:9 needs at least 9 pose groups",
    );
}

#[test]
fn the_selection_and_the_uncertainty_are_in_the_json() {
    let path = d1();
    let doc = json_of(&[path.to_str().unwrap(), "--json"]);
    let sel = &doc.selection;
    assert!(sel.criterion.contains("pose groups"), "{}", sel.criterion);
    let cands = &sel.candidates;
    assert!(cands.len() >= 6);
    for c in cands {
        assert!(c.rmse > 0.0);
        assert!(c.standard_error >= 0.0);
    }
    assert!(
        cands
            .iter()
            .any(|c| c.model == sel.chosen.model && c.prior == sel.chosen.prior)
    );
    let r = &doc.results[0];
    let dev = &r.parameters.deviation_from_nominal;
    let sigma = r.parameters.sigma.as_ref().expect("sigmas");
    // Both maps are ordered by key.
    let (a, b): (Vec<&String>, Vec<&String>) = (dev.keys().collect(), sigma.keys().collect());
    assert_eq!(a, b, "sigma has the keys of deviation_from_nominal");
    assert!(sigma.values().all(|&v| v > 0.0));
    let p = r.prediction.as_ref().and_then(|p| p.position_sigma_mm);
    let p = p.expect("a predicted position sigma");
    assert!(p.is_finite() && p > 0.0);
}

#[test]
fn an_explicit_prior_and_model_override_the_selection() {
    let path = d1();
    let doc = json_of(&[
        path.to_str().unwrap(),
        "--prior",
        "10,1",
        "--model",
        "dh+compliance",
        "--json",
    ]);
    // Scored on the held-out folds all the same (the figure for unseen regions), and used
    // as given whatever the verdict.
    assert_eq!(doc.selection.candidates.len(), 1);
    let prediction = doc.results[0].prediction.as_ref().expect("a prediction");
    assert!(
        prediction
            .unseen_position_rmse_mm
            .expect("an unseen figure")
            > 0.0
    );
    assert_eq!(doc.selection.chosen.model, "dh+compliance");
    let prior = doc.selection.chosen.prior.as_ref().expect("a prior");
    assert_eq!(prior.sigma_mm, 10.0);
    let free = &doc.results[0].parameters.free;
    assert!(free.iter().any(|f| f == "compliance2"), "{free:?}");
}

fn robots() -> (RobotFile, RobotFile) {
    (
        RobotFile::parse(IRB120_NOMINAL, "nominal").unwrap(),
        RobotFile::parse(IRB120_TABLE4, "table4").unwrap(),
    )
}

#[test]
fn a_separate_recording_with_a_moved_anchor_and_a_new_zero_validates_at_the_noise() {
    let (nominal, truth) = robots();
    let noise = 0.01;
    for seed in [3u64, 4, 5] {
        let train = synthesize(
            &truth,
            &nominal,
            &SynthSpec {
                points: 300,
                length_noise_mm: noise,
                seed,
                ..SynthSpec::default()
            },
        );
        let mut other = synthesize(
            &truth,
            &nominal,
            &SynthSpec {
                points: 200,
                length_noise_mm: noise,
                anchor: [380.0, -300.0, 40.0],
                offsets: vec![-120.0],
                seed: seed + 100,
                ..SynthSpec::default()
            },
        );
        other.sessions = vec!["recorded-later".to_string()].into();
        let settings = Settings {
            split: Split::None,
            prior: PriorChoice::Given(None),
            terms: Some(Terms::default()),
            ..Settings::default()
        };
        let cal = calibrate_and_validate(&nominal, &train, Some(&other), &settings).unwrap();
        let v = cal.folds[0].runs[0].validation.as_ref().unwrap();
        assert_eq!(v.points, 200);
        assert!(
            v.after.metrics.rmse < 1.5 * noise,
            "seed {seed}: validation RMSE {} mm",
            v.after.metrics.rmse
        );
        assert!(v.before.metrics.rmse > 10.0 * v.after.metrics.rmse);
    }
}

#[test]
fn validate_on_the_command_line_gives_its_own_block() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.csv");
    let b = dir.path().join("b.csv");
    let synth = |path: &std::path::Path, seed: &str| {
        let out = calibrate(&[
            "--synthetic",
            "150",
            "--seed",
            seed,
            "--write-data",
            path.to_str().unwrap(),
            "--json",
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
    };
    synth(&a, "1");
    synth(&b, "2");
    let doc = json_of(&[
        a.to_str().unwrap(),
        "--validate",
        b.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(doc.split.kind, "none");
    let v = doc.results[0].validation.as_ref().expect("a validation");
    assert_eq!(v.points, 150);
    let after = v.after.rmse;
    assert!(after < 0.05, "{after}");
    assert!(v.before.rmse > after);
}

#[test]
fn inputs_that_cannot_calibrate_are_refused_naming_where() {
    let dir = tempfile::tempdir().unwrap();
    let stuck = dir.path().join("stuck.csv");
    let mut text = String::from("q1,q2,q3,q4,q5,q6,L\n");
    for i in 0..20 {
        text.push_str(&format!("{},10,-10,0,30,0,0\n", i * 3));
    }
    fs::write(&stuck, &text).unwrap();
    refused(&[stuck.to_str().unwrap()], "stuck sensor");
    refused(&[stuck.to_str().unwrap()], "stuck.csv:2 (column L)");

    let outside = dir.path().join("outside.csv");
    fs::write(
        &outside,
        "q1,q2,q3,q4,q5,q6,L\n0,0,0,0,0,0,500\n0,120,0,0,0,0,510\n",
    )
    .unwrap();
    refused(&[outside.to_str().unwrap()], "outside.csv:3 (column q2)");

    let robot = dir.path().join("nan.toml");
    fs::write(
        &robot,
        format!("{IRB120_NOMINAL}anchor_mm = [nan, 1.0, 2.0]\n"),
    )
    .unwrap();
    let path = d1();
    refused(
        &[path.to_str().unwrap(), "--robot", robot.to_str().unwrap()],
        "anchor_mm[0]",
    );
    refused(
        &[path.to_str().unwrap(), "--split", "kfold:500"],
        "kfold:500 needs at least 500 points",
    );
    refused(
        &[path.to_str().unwrap(), "--split", "groups:9"],
        "groups:9 needs at least 9 pose groups",
    );
    refused(&[path.to_str().unwrap(), "--model", "dh+wobble"], "wobble");
    refused(
        &[path.to_str().unwrap(), "--model", "dh+harmonic:65"],
        "the order must be a whole number from 1 to 64",
    );
}

#[test]
fn repeated_inputs_and_points_are_counted_once_with_a_warning() {
    let path = d1();
    let p = path.to_str().unwrap();
    let out = calibrate(&[p, p, "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("given more than once"));
    let doc: Report = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc.points, 120);
}

/// A synthetic tracker cell of `points` random poses, one pose a group (as a random-pose
/// recording grouped by goal position is), in session `label`.
fn random_pose_tracker(points: usize, seed: u64, label: &str) -> cablecal_model::point::Dataset {
    use cablecal_core::calib::params::Measurement;
    use cablecal_core::calib::synth::TrackerSynth;
    let (nominal, truth) = robots();
    let mut data = synthesize(
        &truth,
        &nominal,
        &SynthSpec {
            points,
            tool: [30.0, -20.0, 95.0],
            seed,
            tracker: Some(TrackerSynth {
                position_noise_mm: 0.02,
                ..TrackerSynth::standard(Measurement::Point, 1)
            }),
            ..SynthSpec::default()
        },
    );
    for (i, p) in data.points.iter_mut().enumerate() {
        p.group = i;
    }
    data.groups = (0..points).map(|i| format!("{label}:pose{i}")).collect();
    data.sessions = vec![label.to_string()].into();
    data
}

fn tracker_settings() -> Settings {
    Settings {
        measurement: cablecal_core::calib::params::Measurement::Point,
        split: Split::None,
        ..Settings::default()
    }
}

#[test]
fn random_pose_tracker_recordings_are_held_out_by_workspace_region() {
    let (nominal, _) = robots();
    let data = random_pose_tracker(300, 11, "random");
    let cal = calibrate_and_validate(&nominal, &data, None, &tracker_settings()).unwrap();
    let sel = cal.folds[0].selection.as_ref().unwrap();
    assert_eq!(sel.kind.name(), "regions", "{}", sel.criterion);
    assert!(sel.criterion.contains("single poses"), "{}", sel.criterion);
    assert!(!sel.criterion.contains("groups in the training points"));
    // Five compact regions, none of them one pose.
    assert_eq!(sel.fold_sizes().len(), 5);
    assert!(
        sel.fold_sizes().iter().all(|&n| n >= 20),
        "{:?}",
        sel.fold_sizes()
    );
    assert_eq!(sel.fold_sizes().iter().sum::<usize>(), 300);
    assert_eq!(sel.verdict.name(), "calibrated", "{}", sel.verdict.reason());
}

/// `--validate` on a recording of a placement the inputs had keeps the trained transform:
/// its figure is the calibrated robot in the trained setup, nothing refitted.
#[test]
fn a_validation_recording_of_a_trained_setup_keeps_its_transform() {
    use cablecal_core::calib::metrics::Metrics;
    use cablecal_core::calib::residual::MeasurementModel;
    let (nominal, _) = robots();
    let all = random_pose_tracker(260, 5, "cell");
    let train = all.subset(&(0..240).collect::<Vec<_>>());
    let same = all.subset(&(240..260).collect::<Vec<_>>());
    let cal = calibrate_and_validate(&nominal, &train, Some(&same), &tracker_settings()).unwrap();
    let run = &cal.folds[0].runs[0];
    let v = run.validation.as_ref().unwrap();
    assert!(v.after.refitted.is_empty(), "{:?}", v.after.refitted);
    let model = MeasurementModel::new(&cal.layout, &same.points);
    let mut rows = model.residual_vec(&run.x);
    model.unweighted(&mut rows);
    let direct = Metrics::of_rows(cal.layout.measurement(), &rows).unwrap();
    assert!(
        (direct.rmse - v.after.metrics.rmse).abs() < 1e-12,
        "{direct:?} vs {v:?}"
    );
    // The same points as a placement of their own: the transform is refitted on them.
    let mut moved = same.clone();
    moved.sessions = vec!["moved".to_string()].into();
    let cal = calibrate_and_validate(&nominal, &train, Some(&moved), &tracker_settings()).unwrap();
    let v = cal.folds[0].runs[0].validation.as_ref().unwrap();
    assert_eq!(v.after.refitted.len(), 6, "{:?}", v.after.refitted);
    assert!(v.after.refitted.iter().all(|n| n.starts_with("setup_s1_")));
}

/// 200 wide poses of an arm that is exactly its nominal model, 0.05 mm of cable noise.
fn nominal_cell(seed: u64) -> cablecal_model::point::Dataset {
    let (nominal, _) = robots();
    let spec = SynthSpec {
        points: 200,
        length_noise_mm: 0.05,
        seed,
        ..SynthSpec::default()
    };
    synthesize(&nominal, &nominal, &spec)
}

/// When the arm is its nominal model and only noise is left to fit, no candidate beats the
/// nominal robot on the held-out folds: the verdict is `nominal`, and every method returns
/// the nominal arm with its setup fitted.
#[test]
fn with_nothing_to_gain_the_calibration_is_the_nominal_robot() {
    let (nominal, _) = robots();
    for seed in [1u64, 2, 3] {
        let data = nominal_cell(seed);
        let settings = Settings {
            split: Split::None,
            ..Settings::default()
        };
        let cal = calibrate_and_validate(&nominal, &data, None, &settings).unwrap();
        let fold = &cal.folds[0];
        let sel = fold.selection.as_ref().unwrap();
        assert_eq!(
            sel.verdict.name(),
            "nominal",
            "seed {seed}: {}",
            sel.verdict.reason()
        );
        assert!(fold.nominal);
        let x = &fold.runs[0].x;
        for (j, p) in cal.layout.params().iter().enumerate() {
            if p.group == cablecal_core::calib::params::Group::Dh {
                assert_eq!(x[j], cal.nominal[j], "seed {seed}: {} moved", p.name);
            }
        }
        assert!((sel.unseen_rmse(fold.nominal) - sel.nominal.pooled_rmse()).abs() < 1e-15);
    }
    // In the JSON, with the reason, and the exit code stays 0.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("nominal.csv");
    fs::write(&file, cablecal_core::calib::synth::to_csv(&nominal_cell(4))).unwrap();
    let doc = json_of(&[file.to_str().unwrap(), "--split", "none", "--json"]);
    assert_eq!(doc.selection.verdict.as_deref(), Some("nominal"));
    let reason = doc.selection.reason.as_deref().expect("a reason");
    assert!(reason.contains("nominal robot"), "{reason}");
}

/// Several recordings in one calibration: the selection leaves one recording out, and
/// `--split sessions` judges the joint fit on each recording left out in turn.
#[test]
fn several_recordings_calibrate_jointly_and_leave_one_out() {
    let (nominal, _) = robots();
    let mut data = random_pose_tracker(200, 21, "monday");
    let mut later = random_pose_tracker(200, 22, "tuesday");
    for p in &mut later.points {
        p.group += 200;
    }
    later.sessions = vec!["tuesday".to_string()].into();
    data.extend(later);
    assert_eq!(data.sessions.len(), 2);
    let cal = calibrate_and_validate(&nominal, &data, None, &tracker_settings()).unwrap();
    let sel = cal.folds[0].selection.as_ref().unwrap();
    assert_eq!(sel.kind.name(), "recordings", "{}", sel.criterion);
    assert_eq!(sel.fold_sizes(), vec![200, 200]);
    let settings = Settings {
        split: Split::Sessions,
        ..tracker_settings()
    };
    let cal = calibrate_and_validate(&nominal, &data, None, &settings).unwrap();
    assert_eq!(cal.folds.len(), 2);
    for f in &cal.folds {
        assert_eq!(f.test.len(), 200);
        let s = |i: &usize| data.points[*i].session;
        assert!(f.test.iter().all(|i| s(i) == s(&f.test[0])));
        assert!(f.train.iter().all(|i| s(i) != s(&f.test[0])));
        let after = f.runs[0].after.test.unwrap().rmse;
        assert!(after < 0.1 * f.before.test.unwrap().rmse, "{after}");
    }
}

/// Two cable recordings with the sensor moved between them: each file keeps its own
/// anchor and zero, the joint fit lands at the noise, and a recording left out is judged
/// after refitting its own anchor and zero.
#[test]
fn cable_recordings_each_keep_their_own_anchor() {
    let (nominal, truth) = robots();
    let anchors = [[250.0, -450.0, 10.0], [380.0, -300.0, 40.0]];
    let mut data = cablecal_model::point::Dataset::default();
    for (k, anchor) in anchors.iter().enumerate() {
        let mut day = synthesize(
            &truth,
            &nominal,
            &SynthSpec {
                points: 300,
                anchor: *anchor,
                offsets: vec![-100.0 - 20.0 * k as f64],
                length_noise_mm: 0.01,
                seed: 40 + k as u64,
                ..SynthSpec::default()
            },
        );
        day.sessions = vec![format!("day{}", k + 1)].into();
        for p in &mut day.points {
            p.group += 100 * k;
        }
        day.groups = (0..200).map(|g| format!("day{}:g{g}", k + 1)).collect();
        data.extend(day);
    }
    assert_eq!(data.recordings, vec![0, 1]);
    let settings = Settings {
        split: Split::None,
        ..Settings::default()
    };
    let cal = calibrate_and_validate(&nominal, &data, None, &settings).unwrap();
    assert_eq!(cal.layout.anchors(), 2);
    let run = &cal.folds[0].runs[0];
    let train = run.after.train.rmse;
    assert!(train < 0.015, "joint fit {train} mm");
    // The anchors' distance (blind to the common turn and lift a cable cannot see).
    let est = (cal.layout.anchor_at(&run.x, 0) - cal.layout.anchor_at(&run.x, 1)).norm();
    let true_distance =
        (nalgebra::Vector3::from(anchors[0]) - nalgebra::Vector3::from(anchors[1])).norm();
    assert!(
        (est - true_distance).abs() < 0.05,
        "{est} against {true_distance}"
    );
    let sel = cal.folds[0].selection.as_ref().unwrap();
    assert_eq!(sel.kind.name(), "recordings", "{}", sel.criterion);
    // Each day left out in turn, its anchor and zero refitted on its own points.
    let settings = Settings {
        split: Split::Sessions,
        ..Settings::default()
    };
    let cal = calibrate_and_validate(&nominal, &data, None, &settings).unwrap();
    for f in &cal.folds {
        let after = f.runs[0].after.test.unwrap().rmse;
        assert!(after < 0.02, "left-out day: {after} mm");
        assert!(f.before.test.unwrap().rmse > 10.0 * after);
    }
}

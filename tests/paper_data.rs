//! The paper's own public data (RobotCali D1, 120 points): each of the twelve methods beats
//! the nominal model, and LM and EKF-QIBAS reach the accuracy the project promises, as means over 20
//! seeded random 80/20 splits, with the wide prior (50 mm, 5°) these targets were set for
//! (the default's prior is chosen for unseen pose groups instead; see tests/generalisation.rs),
//! from the rounded joints alone (`--position-model kinematic`, as the paper); the default
//! also reads D1's x, y, z, which makes every figure lower.

use crate::common::{calibrate, d1, stderr};
use cablecal_core::report::Report;
use cablecal_core::report::document::{MetricsDoc, TrainTest};

/// The test metrics of a before-or-after, which a random split has.
fn test_of(t: &TrainTest) -> &MetricsDoc {
    t.test.as_ref().expect("a test set")
}

#[test]
fn d1_every_method_beats_before_and_meets_the_targets() {
    let path = d1();
    let out = calibrate(&[
        path.to_str().unwrap(),
        "--method",
        "all",
        "--repeats",
        "20",
        "--prior",
        "50,5",
        "--model",
        "dh",
        "--position-model",
        "kinematic",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: Report = serde_json::from_slice(&out.stdout).unwrap();
    let mut seen = Vec::new();
    for r in &doc.results {
        let name = r.method.clone();
        let before = test_of(&r.before).rmse;
        let (after, max) = (test_of(&r.after).rmse, test_of(&r.after).max);
        assert!(
            after < before,
            "{name}: after {after} not below before {before}"
        );
        match name.as_str() {
            "lm" => {
                assert!(after <= 0.30, "lm test RMSE {after}");
                assert!(max <= 0.65, "lm test MAX {max}");
            }
            "ekf-qibas" => assert!(after <= 0.40, "ekf-qibas test RMSE {after}"),
            _ => {}
        }
        seen.push(name);
    }
    assert_eq!(
        seen,
        [
            "ekf",
            "bas",
            "ukf",
            "pso",
            "rbf",
            "lm",
            "de",
            "qibas",
            "ga",
            "sa",
            "pf",
            "ekf-qibas"
        ]
    );
}

/// Splits of `doc`'s first result on which the method's test RMSE is below the nominal
/// robot's, and the number of splits.
fn splits_better_than_before(doc: &Report) -> (usize, usize) {
    let repeats = doc.results[0].repeats.as_ref().expect("repeats");
    let better = repeats
        .iter()
        .filter(|r| test_of(&r.after).rmse < test_of(&r.before).rmse)
        .count();
    (better, repeats.len())
}

/// Default settings otherwise, from the joints alone and with the default position model.
#[test]
fn d1_the_ekf_starts_where_the_others_start_and_beats_before_on_the_splits() {
    let path = d1();
    let runs = [("42", "kinematic"), ("1000", "kinematic"), ("42", "auto")];
    for (seed, position) in runs {
        let out = calibrate(&[
            path.to_str().unwrap(),
            "--method",
            "ekf",
            "--repeats",
            "20",
            "--seed",
            seed,
            "--position-model",
            position,
            "--json",
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let doc: Report = serde_json::from_slice(&out.stdout).unwrap();
        let (better, splits) = splits_better_than_before(&doc);
        assert_eq!(splits, 20);
        assert!(
            better >= 19,
            "seeds from {seed}, {position}: EKF better than before on {better} of 20 splits"
        );
    }
}

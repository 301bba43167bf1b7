//! Honest uncertainty on the simulated cell, where the truth is known: over many noise
//! seeds, the true error of every identified parameter must lie within 3σ of the estimate
//! in at least 95% of cases, and the predicted length uncertainty at unseen poses must
//! match the error the calibrated robot really makes there (noise removed).

use cablecal_core::calib::pipeline::{Calibration, MethodRun, Settings, calibrate};
use cablecal_core::calib::residual::MeasurementModel;
use cablecal_core::calib::synth::{SynthSpec, synthesize};
use cablecal_model::kinematics::links_of;
use cablecal_model::point::{Dataset, Point};
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};

const SEEDS: u64 = 20;
const NOISE_MM: f64 = 0.05;

fn lm(nominal: &RobotFile, data: &Dataset) -> Calibration {
    calibrate(nominal, data, &Settings::default()).expect("calibrates")
}

/// RMS over the test points of the estimate's cable-length error against the noise-free
/// truth: `exact` is the data without noise (the true lengths, and x, y, z as the
/// controller computes them at the true angles).
fn true_test_error(cal: &Calibration, run: &MethodRun, exact: &Dataset) -> f64 {
    let fold = &cal.folds[0];
    let points: Vec<Point> = fold.test.iter().map(|&i| exact.points[i].clone()).collect();
    let controller = links_of(&RobotFile::parse(IRB120_NOMINAL, "n").unwrap());
    let model = if cal.anchor_xyz {
        MeasurementModel::anchored(&cal.layout, &points, &controller)
    } else {
        MeasurementModel::new(&cal.layout, &points)
    };
    let r = model.residual_vec(&run.x);
    (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt()
}

/// Over `SEEDS` seeds, the calibration of the noisy data of `data(seed)` against that of
/// its noise-free twin (both `anchored` to x, y, z or not): how many parameter errors lie
/// within 3σ, of how many, and the true test error over the predicted length sigma (RMS
/// over the seeds).
fn coverage(data: impl Fn(u64) -> (Dataset, Dataset), anchored: bool) -> (usize, usize, f64) {
    let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
    let (mut inside, mut cases) = (0usize, 0usize);
    let (mut err_sq, mut sigma_sq) = (0.0, 0.0);
    for seed in 0..SEEDS {
        let (noisy, exact) = data(seed);
        let cal = lm(&nominal, &noisy);
        let reference = lm(&nominal, &exact);
        assert_eq!((cal.anchor_xyz, reference.anchor_xyz), (anchored, anchored));
        let run = &cal.folds[0].runs[0];
        let ideal = &reference.folds[0].runs[0];
        let unc = run.uncertainty.as_ref().expect("LM reports its covariance");
        for (k, &p) in unc.free.iter().enumerate() {
            if !ideal.free.contains(&p) {
                continue;
            }
            cases += 1;
            let z = (run.x[p] - ideal.x[p]).abs() / unc.sigma[k];
            if z <= 3.0 {
                inside += 1;
            } else {
                eprintln!(
                    "seed {seed}: {} off by {z:.1} sigma",
                    cal.layout.params()[p].name
                );
            }
        }
        err_sq += true_test_error(&cal, run, &exact).powi(2);
        sigma_sq += run.test_length_sigma_mm.expect("a length sigma").powi(2);
    }
    (inside, cases, (err_sq / sigma_sq).sqrt())
}

fn assert_honest((inside, cases, ratio): (usize, usize, f64)) {
    let share = inside as f64 / cases as f64;
    eprintln!(
        "coverage {inside}/{cases} = {share:.3}; true test error / predicted sigma = {ratio:.3}"
    );
    assert!(
        share >= 0.95,
        "only {inside} of {cases} parameter errors within 3 sigma"
    );
    assert!(
        (1.0 / 1.5..=1.5).contains(&ratio),
        "true/predicted error ratio {ratio}"
    );
}

/// The noisy and the noise-free data of one seed (300 wide poses, the noise only on the
/// lengths).
fn cell(seed: u64) -> (Dataset, Dataset) {
    let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
    let truth = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
    let spec = SynthSpec {
        points: 300,
        length_noise_mm: NOISE_MM,
        seed,
        ..SynthSpec::default()
    };
    let noisy = synthesize(&truth, &nominal, &spec);
    let exact = SynthSpec {
        length_noise_mm: 0.0,
        ..spec
    };
    (noisy, synthesize(&truth, &nominal, &exact))
}

#[test]
fn sigmas_cover_the_true_errors_and_predict_the_error_at_unseen_poses() {
    assert_honest(coverage(|seed| cell(500 + seed), false));
}

/// The same on an export that rounds its joints to 0.1° and its x, y, z (the controller's
/// flange at the true angles) to 0.1 mm, as RobotCali's: the default anchors the positions
/// to x, y, z, and its sigmas must cover the rounding of x, y, z as well as the lengths'
/// noise. The noise-free twin has the same rounded joints and the exact x, y, z.
#[test]
fn sigmas_stay_honest_when_the_positions_are_anchored_to_rounded_xyz() {
    let round = |v: f64| (v * 10.0).round() / 10.0;
    let rounded = |d: &mut Dataset, xyz: bool| {
        for p in &mut d.points {
            p.q =
                p.q.iter()
                    .map(|q| round(q.to_degrees()).to_radians())
                    .collect();
            if xyz {
                p.xyz = p.xyz.map(|x| x.map(round));
            }
        }
    };
    assert_honest(coverage(
        |seed| {
            let (mut noisy, mut exact) = cell(600 + seed);
            rounded(&mut noisy, true);
            rounded(&mut exact, false);
            (noisy, exact)
        },
        true,
    ));
}

/// Whether the default selection of the first fold turned compliance on, and for each
/// compliant joint the estimate's distance from the truth in sigmas.
fn compliance_choice(truth: &RobotFile, seed: u64) -> (bool, Vec<f64>) {
    let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
    let spec = SynthSpec {
        points: 300,
        length_noise_mm: NOISE_MM,
        seed,
        ..SynthSpec::default()
    };
    let cal = lm(&nominal, &synthesize(truth, &nominal, &spec));
    let fold = &cal.folds[0];
    let on = fold.candidate.terms.compliance;
    let run = &fold.runs[0];
    let mut z = Vec::new();
    if let Some(unc) = run.uncertainty.as_ref().filter(|_| on) {
        for &(joint, p) in cal.layout.compliance() {
            let k = unc
                .free
                .iter()
                .position(|&f| f == p)
                .expect("compliance is free");
            let true_c = (truth.joints[joint].compliance_mdeg_per_m * 1e-3).to_radians();
            z.push((run.x[p] - true_c).abs() / unc.sigma[k]);
        }
    }
    (on, z)
}

#[test]
fn the_selection_turns_compliance_on_only_when_the_arm_bends() {
    let rigid = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
    let mut bending = rigid.clone();
    bending.joints[1].compliance_mdeg_per_m = 60.0;
    bending.joints[2].compliance_mdeg_per_m = -40.0;
    let left_off = (0..SEEDS)
        .filter(|&s| !compliance_choice(&rigid, 700 + s).0)
        .count() as u64;
    eprintln!("rigid arm: compliance left off in {left_off} of {SEEDS} seeds");
    assert!(
        left_off >= 19,
        "compliance chosen for a rigid arm in {} seeds",
        SEEDS - left_off
    );
    for seed in 800..805 {
        let (on, z) = compliance_choice(&bending, seed);
        eprintln!("bending arm, seed {seed}: compliance {on}, |error|/sigma {z:?}");
        assert!(on, "seed {seed}: the selection left compliance off");
        assert!(z.iter().all(|&v| v <= 3.0), "seed {seed}: {z:?} sigma");
    }
}

//! Synthetic recovery: a "true" robot with the paper's Table IV parameters, cable lengths
//! from wide random poses and a known anchor, calibrated from the Table I nominal.

use cablecal_core::calib::method::Method;
use cablecal_core::calib::pipeline::{Calibration, Settings, calibrate};
use cablecal_core::calib::synth::{SynthSpec, synthesize};
use cablecal_model::kinematics::flange_pose;
use cablecal_model::kinematics::links_of;
use cablecal_model::point::Dataset;
use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
use nalgebra::Vector3;

fn robots() -> (RobotFile, RobotFile) {
    (
        RobotFile::parse(IRB120_NOMINAL, "nominal").unwrap(),
        RobotFile::parse(IRB120_TABLE4, "table4").unwrap(),
    )
}

fn run(data: &Dataset, methods: Vec<Method>) -> Calibration {
    let (nominal, _) = robots();
    let settings = Settings {
        methods,
        ..Settings::default()
    };
    calibrate(&nominal, data, &settings).unwrap()
}

#[test]
fn lm_recovers_the_true_robot_from_exact_lengths() {
    let (nominal, truth) = robots();
    let spec = SynthSpec {
        points: 200,
        ..SynthSpec::default()
    };
    let data = synthesize(&truth, &nominal, &spec);
    let cal = run(&data, vec![Method::Lm]);
    let fit = &cal.folds[0].runs[0];
    let test = fit.after.test.unwrap();
    assert!(test.rmse < 1e-6, "test RMSE {} mm", test.rmse);
    assert!(test.max < 1e-5, "test MAX {} mm", test.max);

    // Every identifiable combination is recovered: on fresh wide poses the estimated
    // model predicts the true cable length, and the parameters that no null combination
    // touches equal the true ones.
    let layout = &cal.layout;
    let mut est_links = Vec::new();
    layout.links_from(&fit.x, &mut est_links);
    let true_links = links_of(&truth);
    let anchor = Vector3::from(spec.anchor);
    let est_anchor = layout.anchor(&fit.x);
    let est_tool = layout.tool(&fit.x);
    let offset = fit.x[layout.offset_index(0)];
    let fresh = synthesize(
        &truth,
        &nominal,
        &SynthSpec {
            points: 500,
            seed: 99,
            range_fraction: 1.0,
            ..spec.clone()
        },
    );
    let mut worst: f64 = 0.0;
    for p in &fresh.points {
        let truth_len = (flange_pose(&true_links, &p.q).origin - anchor).norm();
        let est_len =
            (flange_pose(&est_links, &p.q).transform(&est_tool) - est_anchor).norm() + offset;
        worst = worst.max((truth_len - est_len).abs());
    }
    assert!(
        worst < 1e-5,
        "worst prediction error on fresh poses {worst} mm"
    );
    for (i, k, name) in [
        (1, 1, "a2"),
        (2, 1, "a3"),
        (3, 2, "d4"),
        (2, 0, "alpha3"),
        (3, 0, "alpha4"),
        (3, 3, "theta4"),
    ] {
        let est = fit.x[layout.link_param(i, k)];
        let tru = [
            true_links[i].alpha,
            true_links[i].a,
            true_links[i].d,
            true_links[i].theta,
        ][k];
        assert!(
            (est - tru).abs() < 1e-5,
            "{name}: estimated {est}, true {tru}"
        );
    }
    // Only the sum d2 + d3 is seen (axes 2 and 3 are parallel in the nominal model).
    let d23 = fit.x[layout.link_param(1, 2)] + fit.x[layout.link_param(2, 2)];
    assert!(
        (d23 - (true_links[1].d + true_links[2].d)).abs() < 1e-3,
        "d2 + d3 = {d23}"
    );
    the_true_error_sees_only_what_a_cable_cannot(&cal, &nominal, &truth, &spec);
}

/// The true position error of an exact calibration is nil over the whole joint space,
/// once the turn and lift a cable cannot see are taken out: nothing else is left unseen.
/// And it is what `calibrate --json` reports as `truth`.
fn the_true_error_sees_only_what_a_cable_cannot(
    cal: &Calibration,
    nominal: &RobotFile,
    truth: &RobotFile,
    spec: &SynthSpec,
) {
    use cablecal_core::calib::truth::Truth;
    let t = Truth {
        robot: truth.clone(),
        tool_mm: spec.tool,
    };
    let fit = &cal.folds[0].runs[0];
    let calibrated = cal.layout.robot_file(&fit.x, nominal, "calibrated");
    let e = t.calibrated_error(&calibrated, nominal);
    assert!(e.max_mm < 1e-4, "{e:?}");
    let before = t.nominal_error(nominal);
    assert!(before.rmse_mm > 1.0, "{before:?}");
    let doc = cablecal_core::report::truth_of(cal, 0, nominal, &t).unwrap();
    assert_eq!(doc.position_max_mm, e.max_mm);
    assert_eq!(doc.nominal_position_rmse_mm, before.rmse_mm);
}

#[test]
fn lm_reaches_the_noise_floor_with_noisy_lengths() {
    let (nominal, truth) = robots();
    let noise = 0.01;
    let spec = SynthSpec {
        points: 600,
        length_noise_mm: noise,
        offsets: vec![0.0, 3.0],
        ..SynthSpec::default()
    };
    let data = synthesize(&truth, &nominal, &spec);
    let cal = run(&data, vec![Method::Lm]);
    let test = cal.folds[0].runs[0].after.test.unwrap();
    assert!(
        test.rmse < 1.5 * noise,
        "test RMSE {} mm for {noise} mm noise",
        test.rmse
    );
    let before = cal.folds[0].before.test.unwrap();
    assert!(
        before.rmse > 10.0 * test.rmse,
        "before {} after {}",
        before.rmse,
        test.rmse
    );
}

#[test]
fn stochastic_methods_are_bit_for_bit_reproducible() {
    let (nominal, truth) = robots();
    let spec = SynthSpec {
        points: 120,
        length_noise_mm: 0.05,
        ..SynthSpec::default()
    };
    let data = synthesize(&truth, &nominal, &spec);
    let methods: Vec<Method> = Method::ALL
        .iter()
        .copied()
        .filter(|&m| m != Method::Lm)
        .collect();
    let a = run(&data, methods.clone());
    let b = run(&data, methods.clone());
    let bits = |c: &Calibration| -> Vec<Vec<u64>> {
        c.folds[0]
            .runs
            .iter()
            .map(|r| r.x.iter().map(|v| v.to_bits()).collect())
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    let other = calibrate(
        &nominal,
        &data,
        &Settings {
            methods,
            seed: 7,
            ..Settings::default()
        },
    )
    .unwrap();
    assert_ne!(
        bits(&a)[1],
        bits(&other)[1],
        "another seed gives another BAS path"
    );
}

/// A controller export that rounds its joints to 0.1° but computes x, y, z from the exact
/// angles (as RobotCali's does): the automatic position model finds that, anchors the
/// positions to x, y, z and calibrates to near the cable noise, where the rounded joints
/// alone leave the rounding's error. Three synthesis seeds.
#[test]
fn rounded_joints_are_made_good_by_the_controllers_xyz() {
    use cablecal_core::calib::pipeline::PositionModel;
    use cablecal_core::calib::xyz_check::XyzVerdict;
    let (nominal, truth) = robots();
    let round = |v: f64, step: f64| (v / step).round() * step;
    for seed in [7, 8, 9] {
        let spec = SynthSpec {
            points: 300,
            seed,
            length_noise_mm: 0.01,
            joint_noise_deg: 0.0,
            ..SynthSpec::default()
        };
        let mut data = synthesize(&truth, &nominal, &spec);
        for p in &mut data.points {
            p.q =
                p.q.iter()
                    .map(|q| round(q.to_degrees(), 0.1).to_radians())
                    .collect();
            p.xyz = p.xyz.map(|x| x.map(|v| round(v, 0.1)));
        }
        let with = |position| Settings {
            position,
            ..Settings::default()
        };
        let auto = calibrate(&nominal, &data, &with(PositionModel::Auto)).unwrap();
        let check = auto.xyz_check.as_ref().unwrap();
        assert!(auto.anchor_xyz, "seed {seed}: {check:?}");
        assert_eq!(check.verdict, XyzVerdict::Used);
        let joints = calibrate(&nominal, &data, &with(PositionModel::Kinematic)).unwrap();
        assert!(!joints.anchor_xyz && joints.xyz_check.is_none());
        let rmse = |c: &Calibration| c.folds[0].runs[0].after.test.unwrap().rmse;
        let (a, k) = (rmse(&auto), rmse(&joints));
        eprintln!("seed {seed}: xyz-anchored {a:.4} mm, kinematic {k:.4} mm");
        assert!(a < 0.06 && k > 3.0 * a, "seed {seed}: {a} against {k} mm");
    }
}

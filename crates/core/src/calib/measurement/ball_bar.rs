//! The ball-bar: a telescopic bar of known nominal length between a ball fixed in the cell
//! and a ball on the flange, reading how much longer or shorter it is than nominal. Each
//! setup places the fixed ball anew, so every session has its own centre, found from the
//! data; the nominal length is known, so no zero is fitted and the bar's scale is the
//! arm's. The observation is the cable's (a distance from a fixed point to a point on the
//! flange), so this file is all a ball-bar adds: its facts, and the proof on a synthetic
//! cell that it calibrates an arm to its noise floor. Its input is a mapped CSV (a
//! `[distance]` section, see `input::tracker_csv`).

use super::{AnchorPer, Facts, Placement, ReadingKind, Zero};

pub(super) const BALL_BAR: Facts = Facts {
    name: "ballbar",
    reading: ReadingKind::Length,
    placement: Placement::Anchor,
    anchors: AnchorPer::Session,
    zero: Zero::Known,
    mapped: true,
    description: "a ball-bar's length (from a ball fixed for each setup)",
};

#[cfg(test)]
mod tests {
    use crate::calib::params::Measurement;
    use crate::calib::pipeline::{Settings, calibrate};
    use crate::calib::truth::Truth;
    use crate::input::tracker_csv::{Mapping, parse_tracker_csv};
    use cablecal_model::kinematics::{flange_pose, links_of};
    use cablecal_model::rng::Rng;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
    use nalgebra::Vector3;
    use std::fmt::Write;

    /// The bar's nominal length, mm, and its readings' noise (a ball-bar reads to about a
    /// micrometre).
    const BAR_MM: f64 = 150.0;
    const NOISE_MM: f64 = 0.001;

    /// The fixed balls' centres of the four setups, base frame, mm: in front of the arm,
    /// left, right, high and low.
    const CENTRES: [[f64; 3]; 4] = [
        [380.0, 0.0, 350.0],
        [300.0, 220.0, 250.0],
        [300.0, -220.0, 450.0],
        [420.0, 60.0, 150.0],
    ];

    /// The shipped mapping (its nominal length is [`BAR_MM`]).
    const MAPPING: &str = include_str!("../../../../../config/mappings/ball-bar.toml");

    fn robot(text: &str, tool: [f64; 3]) -> RobotFile {
        let mut r = RobotFile::parse(text, "irb120").unwrap();
        r.cable.tool_mm = tool;
        r
    }

    /// The joints (radians) at which the `nominal` arm puts its `tool` ball at the bar's
    /// nominal length from `centre`: random joints, then the first joint turned so that
    /// the ball lies on that sphere (a turn about the base axis moves it on a circle).
    fn pose_on_sphere(
        nominal: &RobotFile,
        tool: &Vector3<f64>,
        centre: &Vector3<f64>,
        rng: &mut Rng,
    ) -> Option<Vec<f64>> {
        let joints = &nominal.joints;
        let mut q: Vec<f64> = joints
            .iter()
            .map(|j| rng.range(0.6 * j.min_deg, 0.6 * j.max_deg).to_radians())
            .collect();
        let p = flange_pose(&links_of(nominal), &q).transform(tool);
        let (r, rc) = (p.xy().norm(), centre.xy().norm());
        let dz = p.z - centre.z;
        let cos = (r * r + rc * rc + dz * dz - BAR_MM * BAR_MM) / (2.0 * r * rc);
        if cos.abs() > 1.0 {
            return None;
        }
        let side = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
        let target = centre.y.atan2(centre.x) + side * cos.acos();
        let turn = target - p.y.atan2(p.x);
        q[0] = (q[0] + turn + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let limit = joints[0].max_deg.min(-joints[0].min_deg).to_radians();
        (q[0].abs() < limit).then_some(q)
    }

    /// A ball-bar export of `per_setup` poses per setup: the true arm (the paper's Table IV
    /// robot with a ball 1.5 mm off the nominal one) read through the bar at the poses
    /// that put the nominal arm's ball on the sphere of each setup.
    fn export(seed: u64, per_setup: usize) -> (String, RobotFile, Truth) {
        let nominal_tool = [0.0, 0.0, 60.0];
        let true_tool = [0.8, -0.6, 61.2];
        let nominal = robot(IRB120_NOMINAL, nominal_tool);
        let truth = robot(IRB120_TABLE4, true_tool);
        let mut rng = Rng::new(seed);
        let mut csv = String::from("setup,q1,q2,q3,q4,q5,q6,deviation_mm\n");
        for (s, c) in CENTRES.iter().enumerate() {
            let centre = Vector3::from(*c);
            let mut n = 0;
            while n < per_setup {
                let Some(q) =
                    pose_on_sphere(&nominal, &Vector3::from(nominal_tool), &centre, &mut rng)
                else {
                    continue;
                };
                let ball = flange_pose(&links_of(&truth), &q).transform(&Vector3::from(true_tool));
                let reading = (ball - centre).norm() - BAR_MM + NOISE_MM * rng.normal();
                let deg: Vec<String> = q.iter().map(|v| format!("{}", v.to_degrees())).collect();
                writeln!(csv, "s{s},{},{reading}", deg.join(",")).unwrap();
                n += 1;
            }
        }
        let truth = Truth {
            robot: truth,
            tool_mm: true_tool,
        };
        (csv, nominal, truth)
    }

    #[test]
    fn the_mapping_implies_the_ball_bar() {
        let mapping = Mapping::parse(MAPPING, "ball-bar.toml").unwrap();
        assert_eq!(
            Measurement::implied(Some(mapping.reading())),
            Measurement::parse("ballbar")
        );
    }

    #[test]
    fn a_ball_bar_cell_is_calibrated_to_its_noise_floor() {
        let mapping = Mapping::parse(MAPPING, "ball-bar.toml").unwrap();
        for seed in [1, 2, 3] {
            let (csv, nominal, truth) = export(seed, 60);
            let limits: Vec<(f64, f64)> = nominal
                .joints
                .iter()
                .map(|j| (j.min_deg, j.max_deg))
                .collect();
            let data = parse_tracker_csv(&csv, "bar.csv", &mapping, &limits, "file1").unwrap();
            assert_eq!(data.sessions.len(), CENTRES.len());
            let settings = Settings {
                measurement: Measurement::parse("ballbar").unwrap(),
                seed,
                ..Settings::default()
            };
            let cal = calibrate(&nominal, &data, &settings).unwrap();
            let fold = &cal.folds[0];
            let run = &fold.runs[0];
            let calibrated = cal.layout.robot_file(&run.x, &nominal, "calibrated");
            let after = truth.calibrated_error(&calibrated, &nominal);
            let before = truth.nominal_error(&nominal);
            let test = run.after.test.expect("a random split holds points out");
            let sigma = run.prediction.as_ref().unwrap().position_sigma_mm;
            eprintln!(
                "seed {seed}: true error {:.5} mm (nominal {:.3}), sigma {sigma:.5}, \
                 held-out bar RMSE {:.5} mm, before {:.4}",
                after.rmse_mm,
                before.rmse_mm,
                test.rmse,
                fold.before.test.unwrap().rmse
            );
            // The held-out readings are explained to the bar's noise, and the arm is as
            // good as its predicted sigma says everywhere in the workspace.
            assert!(test.rmse < 1.5 * NOISE_MM, "seed {seed}: {}", test.rmse);
            assert!(after.rmse_mm < 2.0 * sigma.max(NOISE_MM), "seed {seed}");
            assert!(after.rmse_mm < 0.01 * before.rmse_mm, "seed {seed}");
        }
    }
}

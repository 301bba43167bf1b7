//! Whether the inputs' x, y, z can stand in for precision the recorded joints lost.
//!
//! A controller export such as RobotCali's rounds the joint angles (to 0.1°) but computes
//! its flange position x, y, z from the full-precision angles with its own DH table. Where
//! that rounding costs more than the x, y, z's own resolution, the xyz-anchored position
//! model (x, y, z plus the change of the flange position the calibration makes) removes
//! the rounding error from every point. It is right only if x, y, z really are the
//! controller table's flange at the recorded joints, up to that rounding: the check
//! compares the measured disagreement with the one the rounding predicts.

use cablecal_model::kinematics::{Link, flange_pose, joint_frames};
use cablecal_model::point::Point;

/// The rounding steps looked for, coarsest first (degrees for joints, mm for x, y, z).
/// Values on none of them count as unrounded.
const STEPS: [f64; 4] = [1.0, 0.1, 0.01, 0.001];

/// The measured disagreement must lie within this factor (either way) of the predicted.
pub const AGREEMENT_FACTOR: f64 = 1.5;

/// The joints' rounding must cost at least this many times the x, y, z's own resolution
/// for the x, y, z to be worth using.
pub const GAIN_FACTOR: f64 = 2.0;

/// What the check found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XyzVerdict {
    /// x, y, z agree with the controller table as the rounding predicts, and help.
    Used,
    /// Some input point has no x, y, z.
    Missing,
    /// The joints are (nearly) unrounded: x, y, z would add their own resolution only.
    PreciseJoints,
    /// x, y, z disagree with the controller table at the recorded joints by more (or less)
    /// than the rounding explains: another table, another tool frame or not a flange.
    Inconsistent,
}

impl XyzVerdict {
    /// The JSON name.
    pub fn name(self) -> &'static str {
        match self {
            XyzVerdict::Used => "used",
            XyzVerdict::Missing => "missing",
            XyzVerdict::PreciseJoints => "precise-joints",
            XyzVerdict::Inconsistent => "inconsistent",
        }
    }
}

/// The check's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct XyzCheck {
    /// Points that have x, y, z.
    pub points: usize,
    /// The rounding step found in every joint's values, degrees (0: none found).
    pub joint_step_deg: Vec<f64>,
    /// The rounding step of x, y, z, mm (0: none found).
    pub xyz_step_mm: f64,
    /// RMS 3-D distance between x, y, z and the controller table's flange at the recorded
    /// joints, mm.
    pub rms_mm: f64,
    /// The part of that distance the joints' rounding predicts (RMS), mm.
    pub rounding_mm: f64,
    /// The whole predicted distance: the joints' rounding and that of x, y, z, mm.
    pub expected_mm: f64,
    pub verdict: XyzVerdict,
}

/// Checks the x, y, z of `points` against the controller's `links`.
pub fn check(links: &[Link], points: &[Point]) -> XyzCheck {
    let with: Vec<(&Point, [f64; 3])> = points
        .iter()
        .filter_map(|p| p.xyz.map(|x| (p, x)))
        .collect();
    let joints = links.len();
    let joint_step_deg: Vec<f64> = (0..joints)
        .map(|j| step_of(with.iter().map(|(p, _)| p.q[j].to_degrees())))
        .collect();
    let xyz_step_mm = step_of(with.iter().flat_map(|(_, x)| *x));
    let (mut distance, mut rounding) = (0.0, 0.0);
    for (p, xyz) in &with {
        let flange = flange_pose(links, &p.q).origin;
        distance += (nalgebra::Vector3::from(*xyz) - flange).norm_squared();
        rounding += rounding_variance(links, &p.q, flange, &joint_step_deg);
    }
    let n = with.len().max(1) as f64;
    let own = 3.0 * xyz_step_mm * xyz_step_mm / 12.0;
    let (rms_mm, rounding_mm) = ((distance / n).sqrt(), (rounding / n).sqrt());
    let expected_mm = (rounding / n + own).sqrt();
    let verdict = if with.len() < points.len() || points.is_empty() {
        XyzVerdict::Missing
    } else if rounding_mm < GAIN_FACTOR * own.sqrt() || rounding_mm == 0.0 {
        XyzVerdict::PreciseJoints
    } else if rms_mm > AGREEMENT_FACTOR * expected_mm || rms_mm * AGREEMENT_FACTOR < expected_mm {
        XyzVerdict::Inconsistent
    } else {
        XyzVerdict::Used
    };
    XyzCheck {
        points: with.len(),
        joint_step_deg,
        xyz_step_mm,
        rms_mm,
        rounding_mm,
        expected_mm,
        verdict,
    }
}

/// The coarsest of [`STEPS`] every value is a multiple of, or 0. Values that never change
/// tell nothing about their rounding: 0 too.
fn step_of(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let mut all = values.clone();
    let first = all.next();
    if all.all(|v| Some(v) == first) {
        return 0.0;
    }
    let on = |s: f64| {
        values.clone().all(|v| {
            let k = v / s;
            (k - k.round()).abs() <= 1e-6
        })
    };
    STEPS.into_iter().find(|&s| on(s)).unwrap_or(0.0)
}

/// Expected squared displacement (mm²) of the `flange` origin at `q` from rounding each
/// joint to its step (a uniform error of variance step²/12 per joint, independent between
/// joints).
fn rounding_variance(
    links: &[Link],
    q: &[f64],
    flange: nalgebra::Vector3<f64>,
    step_deg: &[f64],
) -> f64 {
    joint_frames(links, q)
        .iter()
        .zip(step_deg)
        .map(|((axis, origin, _), step)| {
            let lever = axis.cross(&(flange - origin)).norm_squared();
            let s = step.to_radians();
            lever * s * s / 12.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::kinematics::links_of;
    use cablecal_model::point::Reading;
    use cablecal_model::rng::Rng;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};

    fn links(text: &str) -> Vec<Link> {
        links_of(&RobotFile::parse(text, "r.toml").unwrap())
    }

    /// Points at random joints whose x, y, z `controller` computes at the exact joints,
    /// the joints then rounded to `step` degrees (0: kept) and x, y, z to 0.1 mm.
    fn points(controller: &[Link], step: f64, n: usize) -> Vec<Point> {
        let mut rng = Rng::new(5);
        let round = |v: f64, s: f64| if s > 0.0 { (v / s).round() * s } else { v };
        (0..n)
            .map(|_| {
                let q: Vec<f64> = (0..6).map(|_| rng.range(-60.0, 60.0)).collect();
                let exact: Vec<f64> = q.iter().map(|v| v.to_radians()).collect();
                let o = flange_pose(controller, &exact).origin;
                Point {
                    q: q.iter().map(|&v| round(v, step).to_radians()).collect(),
                    reading: Reading::Length(500.0),
                    session: 0,
                    xyz: Some([round(o.x, 0.1), round(o.y, 0.1), round(o.z, 0.1)]),
                    group: 0,
                }
            })
            .collect()
    }

    #[test]
    fn rounded_joints_with_the_controllers_own_xyz_are_used() {
        let nominal = links(IRB120_NOMINAL);
        let c = check(&nominal, &points(&nominal, 0.1, 200));
        assert_eq!(c.verdict, XyzVerdict::Used, "{c:?}");
        assert_eq!(c.joint_step_deg, vec![0.1; 6]);
        assert_eq!(c.xyz_step_mm, 0.1);
        let ratio = c.rms_mm / c.expected_mm;
        assert!((0.85..1.15).contains(&ratio), "{c:?}");
    }

    #[test]
    fn unrounded_joints_make_xyz_useless_and_missing_xyz_is_said() {
        let nominal = links(IRB120_NOMINAL);
        let c = check(&nominal, &points(&nominal, 0.0, 50));
        assert_eq!(c.verdict, XyzVerdict::PreciseJoints, "{c:?}");
        assert_eq!(c.joint_step_deg, vec![0.0; 6]);
        let mut some = points(&nominal, 0.1, 50);
        some[7].xyz = None;
        let c = check(&nominal, &some);
        assert_eq!((c.verdict, c.points), (XyzVerdict::Missing, 49));
        assert_eq!(check(&nominal, &[]).verdict, XyzVerdict::Missing);
    }

    #[test]
    fn a_joint_that_never_moves_tells_nothing_of_its_rounding() {
        assert_eq!(step_of([30.0, 30.0, 30.0].into_iter()), 0.0);
        assert_eq!(step_of([30.0, 30.5, 29.0].into_iter()), 0.1);
        assert_eq!(step_of([30.0, 31.0, 29.0].into_iter()), 1.0);
        assert_eq!(step_of([30.0, 30.0004, 29.0].into_iter()), 0.0);
    }

    #[test]
    fn xyz_of_another_table_are_refused() {
        // x, y, z computed by the Table IV robot, checked against the nominal table (as
        // when a calibrated robot without its controller table is given as nominal).
        let c = check(
            &links(IRB120_NOMINAL),
            &points(&links(IRB120_TABLE4), 0.1, 200),
        );
        assert_eq!(c.verdict, XyzVerdict::Inconsistent, "{c:?}");
        assert!(c.rms_mm > AGREEMENT_FACTOR * c.expected_mm, "{c:?}");
    }
}

//! A closed-form first guess of a tracker calibration's cell: where each tracker setup
//! stands (a rigid transform from the base frame to the tracker's), where the target sits
//! on the flange, and how it is turned, from the nominal arm. The nonlinear fits then start
//! inside the right basin without any configured guess, whatever frame the tracker uses.

use cablecal_model::kinematics::{Link, Pose, flange_pose};
use cablecal_model::point::Point;
use nalgebra::{Matrix3, Vector3};

/// The first guess: per session the rotation and translation mapping base-frame points
/// into the tracker's frame, the target point in the flange (mm), and the target's turn in
/// the flange (identity when no orientation is measured).
#[derive(Debug, Clone, PartialEq)]
pub struct CellGuess {
    pub setups: Vec<(Matrix3<f64>, Vector3<f64>)>,
    pub target: Vector3<f64>,
    pub turn: Matrix3<f64>,
}

/// Rounds of alternating between the setups and the target point.
const ROUNDS: usize = 30;

/// The rotation and translation that best map the points `a` onto `b` (least squares,
/// Kabsch): `None` for fewer than three points or points on one line.
pub fn rigid_fit(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    if a.len() < 3 || a.len() != b.len() {
        return None;
    }
    let n = a.len() as f64;
    let (ca, cb) = (
        a.iter().sum::<Vector3<f64>>() / n,
        b.iter().sum::<Vector3<f64>>() / n,
    );
    let h: Matrix3<f64> = a
        .iter()
        .zip(b)
        .map(|(p, q)| (p - ca) * (q - cb).transpose())
        .sum();
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    if svd.singular_values[1] <= 1e-9 * svd.singular_values[0].max(1e-300) {
        return None;
    }
    let d = (vt.transpose() * u.transpose()).determinant().signum();
    let r = vt.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    Some((r, cb - r * ca))
}

/// The rotation nearest (Frobenius) to `m`.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(vt)) => {
            let d = (u * vt).determinant().signum();
            u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt
        }
        _ => Matrix3::identity(),
    }
}

fn measured(p: &Point) -> Vector3<f64> {
    p.target()
        .map_or_else(Vector3::zeros, |t| Vector3::from(t.position))
}

/// The setup of every session placed from the nominal `links` and a known target point:
/// `None` for a session whose points cannot place it (none, too few, or collinear).
pub fn place_setups(
    links: &[Link],
    points: &[Point],
    target: &Vector3<f64>,
    sessions: usize,
) -> Vec<Option<(Matrix3<f64>, Vector3<f64>)>> {
    let poses: Vec<Pose> = points.iter().map(|p| flange_pose(links, &p.q)).collect();
    setups_for(points, &poses, target, sessions)
}

/// The setup of every session from flange poses `poses` and a target point: `None` for a
/// session whose points cannot place it.
fn setups_for(
    points: &[Point],
    poses: &[Pose],
    target: &Vector3<f64>,
    sessions: usize,
) -> Vec<Option<(Matrix3<f64>, Vector3<f64>)>> {
    (0..sessions)
        .map(|s| {
            let (a, b): (Vec<_>, Vec<_>) = points
                .iter()
                .zip(poses)
                .filter(|(p, _)| p.session == s)
                .map(|(p, f)| (f.transform(target), measured(p)))
                .unzip();
            rigid_fit(&a, &b)
        })
        .collect()
}

/// The target point that best fits the setups (closed form: every setup is a rotation).
fn target_for(
    points: &[Point],
    poses: &[Pose],
    setups: &[(Matrix3<f64>, Vector3<f64>)],
) -> Vector3<f64> {
    let sum: Vector3<f64> = points
        .iter()
        .zip(poses)
        .map(|(p, f)| {
            let (r, u) = &setups[p.session];
            f.rotation.transpose() * (r.transpose() * (measured(p) - u) - f.origin)
        })
        .sum();
    sum / points.len().max(1) as f64
}

/// First guess from the nominal `links` and the measured points (every one with a target),
/// starting from the target point `target0`. `None` when some session with points has too
/// few (or collinear) ones to be placed.
pub fn guess(
    links: &[Link],
    points: &[Point],
    sessions: usize,
    target0: Vector3<f64>,
) -> Option<CellGuess> {
    let poses: Vec<Pose> = points.iter().map(|p| flange_pose(links, &p.q)).collect();
    let mut target = target0;
    let mut setups = vec![(Matrix3::identity(), Vector3::zeros()); sessions];
    for _ in 0..ROUNDS {
        for (s, found) in setups_for(points, &poses, &target, sessions)
            .into_iter()
            .enumerate()
        {
            match found {
                Some(t) => setups[s] = t,
                None if points.iter().any(|p| p.session == s) => return None,
                None => {}
            }
        }
        target = target_for(points, &poses, &setups);
    }
    let turn_sum: Matrix3<f64> = points
        .iter()
        .zip(&poses)
        .filter_map(|(p, f)| {
            let y = p.target()?.rotation?;
            let y = Matrix3::from_fn(|a, b| y[a][b]);
            Some((setups[p.session].0 * f.rotation).transpose() * y)
        })
        .sum();
    let turn = if turn_sum == Matrix3::zeros() {
        Matrix3::identity()
    } else {
        nearest_rotation(&turn_sum)
    };
    Some(CellGuess {
        setups,
        target,
        turn,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::rotation::small_turn;
    use cablecal_model::kinematics::links_of;
    use cablecal_model::point::{Reading, Target};
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};

    #[test]
    fn recovers_an_exact_cell() {
        let links = links_of(&RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap());
        let setup = [
            (
                small_turn(0.3, 1.4, -2.2).0,
                Vector3::new(800.0, -2500.0, 120.0),
            ),
            (
                small_turn(2.0, -0.2, 0.4).0,
                Vector3::new(-300.0, 10.0, 50.0),
            ),
        ];
        let target = Vector3::new(20.0, -35.0, 80.0);
        let turn = small_turn(0.5, 0.1, -1.0).0;
        let points: Vec<Point> = (0..40)
            .map(|i| {
                let t = i as f64;
                let q: Vec<f64> = (0..6)
                    .map(|j| 0.8 * (0.37 * t + 1.1 * j as f64).sin())
                    .collect();
                let f = flange_pose(&links, &q);
                let (r, u) = setup[i % 2];
                let y = r * f.rotation * turn;
                Point {
                    q,
                    session: i % 2,
                    xyz: None,
                    group: 0,
                    reading: Reading::Target(Target {
                        position: (r * f.transform(&target) + u).into(),
                        rotation: Some(std::array::from_fn(|a| std::array::from_fn(|b| y[(a, b)]))),
                        sigma_mm: None,
                        sigma_deg: None,
                    }),
                }
            })
            .collect();
        let g = guess(&links, &points, 2, Vector3::zeros()).unwrap();
        // A start for the fits, not their result: well inside a millimetre and a degree.
        assert!((g.target - target).norm() < 0.5, "{}", g.target);
        assert!((g.turn - turn).norm() < 1e-3);
        for (s, (r, u)) in setup.iter().enumerate() {
            assert!((g.setups[s].0 - r).norm() < 1e-3);
            assert!((g.setups[s].1 - u).norm() < 1.0);
        }
        assert!(rigid_fit(&[Vector3::x(); 2], &[Vector3::y(); 2]).is_none());
    }
}

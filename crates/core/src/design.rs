//! Experiment design: which poses a cable calibration should measure. A pose is worth what
//! it removes from the predicted position error of the calibrated robot over the whole
//! workspace (an I-optimal design): the average over random poses within the joint limits
//! of the variance of the cable point, the same figure `calibrate` reports as
//! `prediction.position_sigma_mm`.
//!
//! Poses are chosen greedily from a candidate set, each the one that lowers that figure
//! most given those before it, so every prefix of the order is itself a good design: a run
//! may stop after any of them. With the information matrix `M` of the poses chosen so far
//! (a weak prior to begin with), its inverse `B`, the test poses' weight `W = mean GᵀG`
//! (`G` the point's derivative) and a candidate's row `j`, measuring it lowers
//! `trace(W B)` by `(jᵀBWBj) / (1 + jᵀBj)` (Sherman–Morrison). Each candidate's `Bj`, `jᵀBj`
//! and `jᵀBWBj` are updated in place after every choice, so one choice costs a few passes
//! over the candidates, not a matrix inverse each.
//!
//! The parameters are the model's structurally identifiable ones (arm, cable point, anchor
//! and zero; gravity compliance too when asked), columns scaled to unit RMS over the
//! candidates so that the prior weighs them alike.

use crate::calib::identify::{random_poses, structural};
use crate::calib::params::{Group, Layout, ModelKind};
use crate::calib::residual::MeasurementModel;
use crate::calib::solve::rows::RowModel;
use cablecal_model::kinematics::links_of;
use cablecal_model::point::{Point, Reading};
use cablecal_model::robot::RobotFile;
use nalgebra::{DMatrix, DVector, Vector3};
use rayon::prelude::*;

/// Test poses the workspace's error is averaged over (as `calibrate`'s prediction).
const TEST_POSES: usize = 400;

/// The prior's weight, in the scaled units: a fiftieth of one pose's information.
const PRIOR: f64 = 0.02;

/// What the design is for.
#[derive(Debug, Clone)]
pub struct DesignSpec<'a> {
    /// The nominal robot, with the cable point guess in `cable.tool_mm`.
    pub robot: &'a RobotFile,
    /// The anchor guess, base frame, mm.
    pub anchor_mm: [f64; 3],
    /// The expected standard deviation of one point's cable length (the fit's residual),
    /// mm: it scales the predicted figures.
    pub noise_mm: f64,
    /// Plan for the gravity compliance the model selection may add.
    pub compliance: bool,
    /// Seed of the test poses and the structural analysis.
    pub seed: u64,
}

/// The chosen poses and what each prefix predicts.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Indices into the candidates, in the order chosen.
    pub order: Vec<usize>,
    /// After the first k + 1 poses: the RMS over the test poses of the cable point's
    /// predicted 3-D standard deviation, mm.
    pub sigma_mm: Vec<f64>,
}

/// Why no design can be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DesignError {
    #[error("no candidate poses to choose from")]
    NoCandidates,
    #[error("the model has no identifiable parameter")]
    NothingToIdentify,
}

/// A calibration point at joint angles `q` (radians); its length is never read.
fn point(q: &[f64]) -> Point {
    Point {
        q: q.to_vec(),
        reading: Reading::Length(0.0),
        session: 0,
        xyz: None,
        group: 0,
    }
}

/// The model's layout, its nominal vector and its free parameters.
fn free_parameters(spec: &DesignSpec<'_>) -> (Layout, Vec<f64>, Vec<usize>) {
    let layout = Layout::new(ModelKind::Dh, &links_of(spec.robot), 1);
    let x = layout.vector_from(spec.robot, Vector3::from(spec.anchor_mm), &[0.0]);
    let mut fixed: Vec<Group> = (1..=layout.harmonic_order() as u8)
        .map(Group::Harmonic)
        .collect();
    if !spec.compliance {
        fixed.push(Group::Compliance);
    }
    let (_, free) = structural(&layout, &x, &limits(spec.robot), &fixed, &[], spec.seed);
    (layout, x, free)
}

/// The robot's joint limits, radians.
fn limits(robot: &RobotFile) -> Vec<(f64, f64)> {
    robot
        .joints
        .iter()
        .map(|j| (j.min_deg.to_radians(), j.max_deg.to_radians()))
        .collect()
}

/// The candidates' rows over `free` (one cable length each) and the test poses' weight,
/// both in units where each column has unit RMS over the candidates.
fn scaled_problem(
    layout: &Layout,
    x: &[f64],
    free: &[usize],
    candidates: &[Point],
    tests: &[Point],
) -> (DMatrix<f64>, DMatrix<f64>) {
    let model = MeasurementModel::new(layout, candidates);
    let ones = vec![1.0; free.len()];
    let mut r = vec![0.0; model.len()];
    let mut rows = DMatrix::zeros(model.len(), free.len());
    model.jacobian(x, free, &ones, &mut r, &mut rows);
    for mut column in rows.column_iter_mut() {
        model.unweighted(column.as_mut_slice());
    }
    let scale: Vec<f64> = (0..free.len())
        .map(|c| {
            let rms = (rows.column(c).norm_squared() / rows.nrows() as f64).sqrt();
            if rms > 0.0 { 1.0 / rms } else { 1.0 }
        })
        .collect();
    for (c, s) in scale.iter().enumerate() {
        rows.column_mut(c).scale_mut(*s);
    }
    let test_model = MeasurementModel::new(layout, tests);
    let mut weight = DMatrix::zeros(free.len(), free.len());
    for i in 0..tests.len() {
        let (_, g) = test_model.position_jacobian(x, i, free, &scale);
        weight += g.transpose() * g;
    }
    weight /= tests.len().max(1) as f64;
    (rows, weight)
}

/// Each candidate's state under the current inverse information `B`.
struct Candidate {
    /// `B j`.
    y: DVector<f64>,
    /// `jᵀ B j`.
    leverage: f64,
    /// `jᵀ B W B j`.
    gain: f64,
    used: bool,
}

/// Chooses up to `n` of `candidates` (joint angles, radians) greedily by the I-criterion.
pub fn i_optimal(
    spec: &DesignSpec<'_>,
    candidates: &[Vec<f64>],
    n: usize,
) -> Result<Design, DesignError> {
    if candidates.is_empty() {
        return Err(DesignError::NoCandidates);
    }
    let (layout, x, free) = free_parameters(spec);
    if free.is_empty() {
        return Err(DesignError::NothingToIdentify);
    }
    let points: Vec<Point> = candidates.iter().map(|q| point(q)).collect();
    let tests = random_poses(&limits(spec.robot), 1, TEST_POSES, spec.seed ^ 0x7e57);
    let (rows, weight) = scaled_problem(&layout, &x, &free, &points, &tests);
    Ok(greedy(&rows, &weight, n, spec.noise_mm))
}

/// The greedy I-optimal order over `rows` (one candidate each) for the test weight
/// `weight`; `noise_mm` scales the predicted sigmas.
pub fn greedy(rows: &DMatrix<f64>, weight: &DMatrix<f64>, n: usize, noise_mm: f64) -> Design {
    let b0 = 1.0 / PRIOR;
    let mut trace = b0 * weight.trace();
    let first_gain = |j: &DVector<f64>| b0 * b0 * (j.transpose() * weight * j)[(0, 0)];
    let mut cands: Vec<Candidate> = (0..rows.nrows())
        .into_par_iter()
        .map(|i| {
            let j: DVector<f64> = rows.row(i).transpose();
            Candidate {
                y: &j * b0,
                leverage: b0 * j.norm_squared(),
                gain: first_gain(&j),
                used: false,
            }
        })
        .collect();
    let mut design = Design {
        order: Vec::with_capacity(n),
        sigma_mm: Vec::with_capacity(n),
    };
    for _ in 0..n.min(rows.nrows()) {
        let Some(best) = best_candidate(&cands) else {
            break;
        };
        let c = &cands[best];
        let (s, d) = (c.y.clone(), 1.0 + c.leverage);
        trace -= c.gain / d;
        cands[best].used = true;
        let ws = weight * &s;
        let sws = s.dot(&ws);
        cands.par_iter_mut().enumerate().for_each(|(i, c)| {
            if c.used {
                return;
            }
            let sj = s.dot(&rows.row(i).transpose());
            let beta = sj / d;
            let wy = ws.dot(&c.y);
            c.gain += beta * beta * sws - 2.0 * beta * wy;
            c.leverage -= beta * sj;
            c.y.axpy(-beta, &s, 1.0);
        });
        design.order.push(best);
        design.sigma_mm.push(noise_mm * trace.max(0.0).sqrt());
    }
    design
}

/// The unused candidate that lowers the criterion most.
fn best_candidate(cands: &[Candidate]) -> Option<usize> {
    cands
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.used)
        .map(|(i, c)| (i, c.gain / (1.0 + c.leverage)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::rng::Rng;

    /// The criterion by brute force: `trace(W (P + Σ jjᵀ)⁻¹)`.
    fn direct(rows: &DMatrix<f64>, weight: &DMatrix<f64>, chosen: &[usize]) -> f64 {
        let p = rows.ncols();
        let mut m = DMatrix::identity(p, p) * PRIOR;
        for &i in chosen {
            let j = rows.row(i).transpose();
            m += &j * j.transpose();
        }
        (weight * m.try_inverse().unwrap()).trace()
    }

    fn random(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = Rng::new(seed);
        DMatrix::from_fn(rows, cols, |_, _| rng.normal())
    }

    #[test]
    fn the_updates_keep_the_criterion_of_the_chosen_poses() {
        let rows = random(300, 8, 1);
        let g = random(40, 8, 2);
        let weight = g.transpose() * &g / 40.0;
        let d = greedy(&rows, &weight, 30, 1.0);
        assert_eq!(d.order.len(), 30);
        for k in [0, 5, 12, 29] {
            let want = direct(&rows, &weight, &d.order[..=k]).sqrt();
            assert!(
                (d.sigma_mm[k] - want).abs() < 1e-9 * want.max(1.0),
                "{k}: {} against {want}",
                d.sigma_mm[k]
            );
        }
        // Each step was the best one: no other single candidate lowers it further.
        let before = &d.order[..10];
        let chosen = direct(&rows, &weight, &d.order[..11]);
        for i in 0..rows.nrows() {
            if d.order[..11].contains(&i) {
                continue;
            }
            let mut other = before.to_vec();
            other.push(i);
            assert!(direct(&rows, &weight, &other) >= chosen - 1e-9);
        }
        let mut seen = d.order.clone();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 30, "no pose twice");
        assert!(d.sigma_mm.windows(2).all(|w| w[1] <= w[0] + 1e-12));
    }
}

//! A radial-basis-function network that learns the position error of the nominal model
//! (the paper's M5): `p(q) = p_nominal(q) + sum_k W_k exp(-|q - c_k|^2 / (2 s^2))`, with a
//! 3-vector `W_k` per centre `c_k` in joint space. Only the cable length is measured, so
//! the weights are fitted by Gauss–Newton on the cable residuals (each step a ridge
//! regression through the cable directions), and the network is judged on the same cable
//! metric as every other method. The kinematic parameters stay at their start values.

use super::Fit;
use super::rows::RowModel;
use nalgebra::{DMatrix, DVector, Vector3};

/// Settings of the RBF network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RbfOptions {
    /// Number of centres; 0 chooses one per ten training points (at least four).
    pub centres: usize,
    /// Ridge weight relative to the mean diagonal of the normal matrix.
    pub ridge: f64,
    /// Gauss–Newton iterations.
    pub iterations: usize,
    pub seed: u64,
}

impl Default for RbfOptions {
    fn default() -> Self {
        RbfOptions {
            centres: 0,
            ridge: 1e-2,
            iterations: 8,
            seed: 1,
        }
    }
}

/// A trained network.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfNet {
    pub centres: Vec<Vec<f64>>,
    pub width: f64,
    pub weights: Vec<Vector3<f64>>,
}

impl RbfNet {
    fn basis(&self, q: &[f64]) -> impl Iterator<Item = f64> + '_ {
        let inv = 1.0 / (2.0 * self.width * self.width);
        let q = q.to_vec();
        self.centres.iter().map(move |c| {
            let d2: f64 = c.iter().zip(&q).map(|(a, b)| (a - b).powi(2)).sum();
            (-d2 * inv).exp()
        })
    }

    /// Learned position correction (mm) at joint angles `q` (radians).
    pub fn correction(&self, q: &[f64]) -> Vector3<f64> {
        self.basis(q)
            .zip(&self.weights)
            .map(|(phi, w)| w * phi)
            .sum()
    }
}

/// Width of the Gaussians: the mean distance from each centre to its nearest neighbour.
fn width_of(centres: &[Vec<f64>]) -> f64 {
    if centres.len() < 2 {
        return 1.0;
    }
    let nearest: f64 = centres
        .iter()
        .enumerate()
        .map(|(i, a)| {
            centres
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, b)| {
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| (x - y).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(f64::MAX, f64::min)
        })
        .sum::<f64>()
        / centres.len() as f64;
    if nearest > 0.0 { nearest } else { 1.0 }
}

/// Trains the network on the training model at the kinematic parameters `x0`.
pub fn rbf(model: &dyn RowModel, x0: &[f64], opts: &RbfOptions) -> Fit {
    let points = model.len() / model.rows().max(1);
    let joints: Vec<Vec<f64>> = (0..points).map(|i| model.point_input(i).to_vec()).collect();
    let k = if opts.centres == 0 {
        (joints.len() / 10).max(4)
    } else {
        opts.centres
    };
    let k = k.min(joints.len().max(1));
    let centres = if joints.is_empty() {
        Vec::new()
    } else {
        cablecal_model::cluster::kmeans(&joints, k, opts.seed)
    };
    let width = width_of(&centres);
    let mut net = RbfNet {
        weights: vec![Vector3::zeros(); centres.len()],
        centres,
        width,
    };
    let n = model.len();
    let dim = 3 * net.centres.len();
    let rmse = |r: &[f64]| (r.iter().map(|v| v * v).sum::<f64>() / n.max(1) as f64).sqrt();
    let (_, r0) = model.directions_with(x0, &|q| net.correction(q));
    let mut history = vec![rmse(&r0)];
    for _ in 0..opts.iterations {
        let (dirs, r) = model.directions_with(x0, &|q| net.correction(q));
        let mut a = DMatrix::zeros(n, dim);
        for i in 0..n {
            let q = model.point_input(i / model.rows());
            for (c, phi) in net.basis(q).enumerate() {
                for d in 0..3 {
                    a[(i, 3 * c + d)] = dirs[i][d] * phi;
                }
            }
        }
        let w = DVector::from_iterator(dim, net.weights.iter().flat_map(|v| [v.x, v.y, v.z]));
        let mut normal = a.transpose() * &a;
        let lambda = opts.ridge * normal.trace() / dim.max(1) as f64;
        for d in 0..dim {
            normal[(d, d)] += lambda;
        }
        let rhs = -(a.transpose() * DVector::from_column_slice(&r) + &w * lambda);
        let Some(step) = normal.cholesky().map(|c| c.solve(&rhs)) else {
            break;
        };
        for (c, v) in net.weights.iter_mut().enumerate() {
            *v += Vector3::new(step[3 * c], step[3 * c + 1], step[3 * c + 2]);
        }
        let (_, r) = model.directions_with(x0, &|q| net.correction(q));
        history.push(rmse(&r));
    }
    Fit {
        x: x0.to_vec(),
        iterations: opts.iterations,
        history,
        correction: Some(net),
        prior: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::params::{Layout, ModelKind};
    use crate::calib::residual::MeasurementModel;
    use crate::calib::synth::{SynthSpec, synthesize};
    use cablecal_model::kinematics::links_of;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};

    #[test]
    fn interpolates_the_training_points_with_a_centre_on_each() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let truth = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
        let spec = SynthSpec {
            points: 40,
            ..SynthSpec::default()
        };
        let data = synthesize(&truth, &nominal, &spec);
        let layout = Layout::new(ModelKind::Dh, &links_of(&nominal), 1);
        let x0 = layout.vector_from(&nominal, Vector3::from(spec.anchor), &[0.0]);
        let model = MeasurementModel::new(&layout, &data.points);
        let opts = RbfOptions {
            centres: 40,
            ridge: 1e-12,
            iterations: 6,
            seed: 3,
        };
        let fit = rbf(&model, &x0, &opts);
        let first = fit.history[0];
        let last = *fit.history.last().unwrap();
        assert!(
            first > 1.0,
            "the nominal model is off by millimetres: {first}"
        );
        assert!(last < 1e-3 * first, "training RMSE {first} -> {last}");
    }
}

//! How sure a calibration is: the covariance of the identified parameters from the final
//! normal equations, and what it predicts for the robot at poses it never saw.
//!
//! With the data Jacobian `J` and the prior's weights `W` in solver units, the fit
//! minimises `|r|² + |W z|²`, so the covariance of the estimate is `s² (JᵀJ + W²)⁻¹`,
//! where `s²` is the residual variance over the effective degrees of freedom
//! `n − tr((JᵀJ + W²)⁻¹ JᵀJ)`. It holds to first order, for the model as given: errors the
//! model cannot represent show up in `s`, not as bias.

use super::identify::random_poses;
use super::residual::MeasurementModel;
use super::solve::lm::Prior;
use super::solve::rows::RowModel;
use nalgebra::DMatrix;

/// Correlations stronger than this are listed.
pub const STRONG_CORRELATION: f64 = 0.9;
/// Random poses over which the position uncertainty is averaged.
const PREDICTION_POSES: usize = 400;

/// The covariance of one estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Uncertainty {
    /// The parameters it covers (full-vector indices).
    pub free: Vec<usize>,
    /// Covariance in internal units (mm, rad, ...).
    pub covariance: DMatrix<f64>,
    /// Standard deviation of each free parameter, internal units.
    pub sigma: Vec<f64>,
    /// Residual standard deviation `s`, mm.
    pub noise_mm: f64,
    /// Effective degrees of freedom of the residual.
    pub dof: f64,
    /// Pairs (positions in `free`) with |correlation| above [`STRONG_CORRELATION`].
    pub correlations: Vec<(usize, usize, f64)>,
}

/// The covariance of the estimate `x` over the parameters `cols` of the training model,
/// with the prior the fit used (if any). `None` when the normal matrix is singular.
pub fn covariance(
    model: &MeasurementModel<'_>,
    x: &[f64],
    cols: &[usize],
    prior: Option<&Prior>,
) -> Option<Uncertainty> {
    let n = model.len();
    let k = cols.len();
    if k == 0 || n == 0 {
        return None;
    }
    let scale = model.layout.solver_scale(cols);
    let mut r = vec![0.0; n];
    let jtj = model.normal_equations(x, cols, &scale, &mut r).gram;
    let mut info = jtj.clone();
    if let Some(p) = prior {
        for (d, w) in p.weight.iter().enumerate() {
            info[(d, d)] += w * w;
        }
    }
    let inverse = info.try_inverse()?;
    let dof = (n as f64 - (&inverse * &jtj).trace()).max(1.0);
    let ssr: f64 = r.iter().map(|v| v * v).sum();
    let s2 = ssr / dof;
    let mut cov = inverse * s2;
    for a in 0..k {
        for b in 0..k {
            cov[(a, b)] *= scale[a] * scale[b];
        }
    }
    let sigma: Vec<f64> = (0..k).map(|d| cov[(d, d)].max(0.0).sqrt()).collect();
    let correlations = strong_correlations(&cov, &sigma);
    Some(Uncertainty {
        free: cols.to_vec(),
        covariance: cov,
        sigma,
        noise_mm: s2.sqrt(),
        dof,
        correlations,
    })
}

fn strong_correlations(cov: &DMatrix<f64>, sigma: &[f64]) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    for a in 0..sigma.len() {
        for b in a + 1..sigma.len() {
            let r = cov[(a, b)] / (sigma[a] * sigma[b]).max(f64::MIN_POSITIVE);
            if r.abs() > STRONG_CORRELATION {
                out.push((a, b, r));
            }
        }
    }
    out.sort_by(|p, q| q.2.abs().total_cmp(&p.2.abs()));
    out
}

/// What the covariance predicts at poses the calibration never saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// RMS over random poses within the joint limits of the 3-D standard deviation of the
    /// cable attachment point, mm (the robot's own uncertainty: anchor and offsets aside).
    pub position_sigma_mm: f64,
    /// The same per axis (the 3-D figure over √3): the error to expect along any one
    /// direction, which is what one cable length measures.
    pub position_sigma_axis_mm: f64,
}

/// The position uncertainty of `unc` at random poses within `limits` (radians).
pub fn predict(
    layout: &super::params::Layout,
    x: &[f64],
    unc: &Uncertainty,
    limits: &[(f64, f64)],
    seed: u64,
) -> Prediction {
    let poses = random_poses(limits, layout.sessions(), PREDICTION_POSES, seed ^ 0x5eed);
    let model = MeasurementModel::new(layout, &poses);
    let ones = vec![1.0; unc.free.len()];
    let mut total = 0.0;
    for i in 0..poses.len() {
        let (_, jp) = model.position_jacobian(x, i, &unc.free, &ones);
        total += (&jp * &unc.covariance * jp.transpose()).trace();
    }
    let mean = total / poses.len().max(1) as f64;
    Prediction {
        position_sigma_mm: mean.sqrt(),
        position_sigma_axis_mm: (mean / 3.0).sqrt(),
    }
}

/// RMS over the points of `model` of the predicted standard deviation of what the test
/// metric measures there that the parameter uncertainty alone causes, mm: the cable
/// length, or a tracker point's 3-D position (its orientation rows aside).
pub fn length_sigma(model: &MeasurementModel<'_>, x: &[f64], unc: &Uncertainty) -> f64 {
    if model.is_empty() {
        return 0.0;
    }
    let ones = vec![1.0; unc.free.len()];
    let mut r = vec![0.0; model.len()];
    let mut jac = DMatrix::zeros(model.len(), unc.free.len());
    model.jacobian(x, &unc.free, &ones, &mut r, &mut jac);
    // In the measured units, not the weighted ones the fit works in.
    for mut column in jac.column_iter_mut() {
        model.unweighted(column.as_mut_slice());
    }
    let m = model.rows();
    let counted = model.measurement().error_rows();
    let mut total = 0.0;
    for i in 0..model.len() {
        if i % m < counted {
            let row = jac.row(i);
            total += (row * &unc.covariance * row.transpose())[(0, 0)];
        }
    }
    (total / (model.len() / m) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::params::{Layout, ModelKind};
    use crate::calib::synth::{SynthSpec, synthesize};
    use cablecal_model::kinematics::links_of;
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};
    use nalgebra::Vector3;

    #[test]
    fn sigma_shrinks_with_the_square_root_of_the_points_and_a_prior_bounds_it() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let truth = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
        let layout = Layout::new(ModelKind::Dh, &links_of(&nominal), 1);
        let spec = |points| SynthSpec {
            points,
            length_noise_mm: 0.05,
            seed: 3,
            ..SynthSpec::default()
        };
        let small = synthesize(&truth, &nominal, &spec(100));
        let large = synthesize(&truth, &nominal, &spec(400));
        let x = layout.vector_from(&nominal, Vector3::new(250.0, -450.0, 10.0), &[0.0]);
        let cols = vec![layout.link_param(1, 1), layout.anchor_index() + 2];
        let s = |d: &cablecal_model::point::Dataset| {
            covariance(&MeasurementModel::new(&layout, &d.points), &x, &cols, None).unwrap()
        };
        let (a, b) = (s(&small), s(&large));
        let ratio = a.sigma[0] / b.sigma[0];
        assert!(ratio > 1.6 && ratio < 2.5, "{ratio}");
        let tight = Prior {
            centre: x.clone(),
            weight: vec![1e3, 0.0],
        };
        let model = MeasurementModel::new(&layout, &small.points);
        let c = covariance(&model, &x, &cols, Some(&tight)).unwrap();
        assert!(
            c.sigma[0] < 0.1 * a.sigma[0],
            "{} {}",
            c.sigma[0],
            a.sigma[0]
        );
    }
}

//! The LM prior toward the nominal robot, and LM run under it.

use super::params::Layout;
use super::residual::MeasurementModel;
use super::solve::Fit;
use super::solve::lm::{LmOptions, Prior, levenberg_marquardt};
use super::spec::{PriorRole, Unit};

/// Prior standard deviation of every harmonic amplitude of order 2 and higher, degrees,
/// whatever the prior of the geometry: such transmission errors are hundredths of a
/// degree, and the many sine and cosine terms of a high order would otherwise trade
/// amplitude between one another wherever the poses leave them nearly collinear.
pub const HIGHER_HARMONIC_SIGMA_DEG: f64 = 0.01;

/// A Gaussian prior toward the nominal DH table and tool point: standard deviations of
/// lengths and angles, and the expected cable noise that weighs them against the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PriorSettings {
    pub sigma_mm: f64,
    pub sigma_deg: f64,
    pub noise_mm: f64,
}

impl Default for PriorSettings {
    /// 50 mm and 5 degrees: far wider than any manufacturing error, so a well-excited
    /// calibration is not biased, yet narrow enough that a poorly excited one cannot wander
    /// metres along directions the data barely sees. Weighed against 0.25 mm of cable error
    /// at first, then against the fit's own residual level.
    fn default() -> Self {
        PriorSettings {
            sigma_mm: 50.0,
            sigma_deg: 5.0,
            noise_mm: 0.25,
        }
    }
}

impl PriorSettings {
    /// The LM prior over `cols`: DH and cable tool parameters pulled toward `nominal`; the
    /// anchor, the offsets, a tracker's setups and its target (whose nominal is only a
    /// guess from the data) are left free of any prior.
    pub fn prior(&self, layout: &Layout, nominal: &[f64], cols: &[usize]) -> Prior {
        let weight = cols
            .iter()
            .map(|&c| {
                let spec = &layout.params()[c].spec;
                match spec.prior {
                    PriorRole::Free => 0.0,
                    PriorRole::HigherHarmonic => {
                        self.noise_mm / (HIGHER_HARMONIC_SIGMA_DEG.to_radians() / 1e-3)
                    }
                    _ if spec.unit == Unit::Rad => {
                        self.noise_mm / (self.sigma_deg.to_radians() / 1e-3)
                    }
                    _ => self.noise_mm / self.sigma_mm,
                }
            })
            .collect();
        Prior {
            centre: nominal.to_vec(),
            weight,
        }
    }
}

/// The filters' initial variances over `cols`, in the SI units of their state (metres,
/// radians): the DH and tool parameters get the prior's own spread, so the EKF starts
/// from the same belief about the nominal robot that LM's prior expresses; everything
/// the prior leaves free (anchor, offsets, gain, joint-error terms) gets `free`.
pub fn initial_variances(
    prior: Option<&PriorSettings>,
    layout: &Layout,
    cols: &[usize],
    free: f64,
) -> Vec<f64> {
    cols.iter()
        .map(|&c| {
            let spec = &layout.params()[c].spec;
            match (prior, spec.prior) {
                (Some(p), PriorRole::Geometry) if spec.unit == Unit::Rad => {
                    p.sigma_deg.to_radians().powi(2)
                }
                (Some(p), PriorRole::Geometry) => (p.sigma_mm * 1e-3).powi(2),
                _ => free,
            }
        })
        .collect()
}

/// LM with the prior, weighed against the fit's own residual level: the prior's noise
/// figure starts at the configured value and is replaced by the training RMSE until the
/// two agree within 10%, so exact data are fitted exactly and noisy data keep the prior.
pub fn lm_with_prior(
    model: &MeasurementModel<'_>,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
    scale: &[f64],
    opts: &LmOptions,
    mut prior: PriorSettings,
) -> Fit {
    let layout = model.layout;
    let mut fit = levenberg_marquardt(
        model,
        x0,
        cols,
        scale,
        opts,
        Some(&prior.prior(layout, nominal, cols)),
    );
    let mut used = prior;
    for _ in 0..PRIOR_REWEIGHTS {
        let rmse = fit.history.last().copied().unwrap_or(0.0);
        if (rmse - prior.noise_mm).abs() <= 0.1 * prior.noise_mm {
            break;
        }
        prior.noise_mm = rmse.max(1e-12);
        let next = levenberg_marquardt(
            model,
            &fit.x,
            cols,
            scale,
            opts,
            Some(&prior.prior(layout, nominal, cols)),
        );
        fit.history.extend_from_slice(&next.history[1..]);
        fit.iterations += next.iterations;
        fit.x = next.x;
        used = prior;
    }
    fit.prior = Some(used.prior(layout, nominal, cols));
    fit
}

/// Re-weightings of the LM prior against the residual level.
const PRIOR_REWEIGHTS: usize = 4;

//! The identification methods selectable by name, and how each one is run from the
//! "before" starting point.

use super::params::Layout;
use super::residual::CableModel;
use super::solve::bas::{BasOptions, beetle_search};
use super::solve::ekf::{EkfOptions, ekf};
use super::solve::lm::{LmOptions, Prior, levenberg_marquardt};
use super::solve::space::{Coordinates, SearchSpace};
use super::solve::{Fit, solver_scale};

/// A method name of `calibrate --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Lm,
    Ekf,
    Bas,
    Qibas,
    EkfQibas,
}

impl Method {
    /// Every method, in the order `--method all` runs them.
    pub const ALL: [Method; 5] = [
        Method::Ekf,
        Method::Bas,
        Method::Lm,
        Method::Qibas,
        Method::EkfQibas,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Lm => "lm",
            Method::Ekf => "ekf",
            Method::Bas => "bas",
            Method::Qibas => "qibas",
            Method::EkfQibas => "ekf-qibas",
        }
    }

    /// Parses one name or `all`.
    pub fn parse_list(s: &str) -> Result<Vec<Method>, String> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim) {
            if part == "all" {
                out.extend(Method::ALL);
                continue;
            }
            let m = Method::ALL
                .iter()
                .copied()
                .find(|m| m.name() == part)
                .ok_or_else(|| {
                    let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
                    format!("unknown method {part:?} (one of {}, all)", names.join(", "))
                })?;
            out.push(m);
        }
        out.dedup();
        Ok(out)
    }
}

/// Settings of every method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodSettings {
    pub lm: LmOptions,
    pub ekf: EkfOptions,
    pub bas: BasOptions,
    pub qibas: BasOptions,
    pub coordinates: Coordinates,
    /// Optional prior toward the nominal robot for the LM fit (off by default).
    pub prior: Option<PriorSettings>,
}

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
    /// The LM prior over `cols`: DH and tool parameters pulled toward `nominal`; the anchor
    /// and the offsets are left free of any prior.
    pub fn prior(&self, layout: &Layout, nominal: &[f64], cols: &[usize]) -> Prior {
        use super::params::Group;
        let weight = cols
            .iter()
            .map(|&c| {
                let info = &layout.params[c];
                match info.group {
                    Group::P0 | Group::Offsets | Group::Gain => 0.0,
                    _ if info.is_angle => self.noise_mm / (self.sigma_deg.to_radians() / 1e-3),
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

impl Default for MethodSettings {
    fn default() -> Self {
        MethodSettings {
            lm: LmOptions::default(),
            ekf: EkfOptions::default(),
            bas: BasOptions {
                iterations: 1500,
                ..BasOptions::default()
            },
            qibas: BasOptions::default(),
            coordinates: Coordinates::Whitened,
            prior: Some(PriorSettings::default()),
        }
    }
}

/// Box bounds of the free parameters (solver units, relative to `x0`): DH lengths within
/// 10 mm and DH angles within 2 degrees of `nominal`, the tool within 50 mm of `nominal`,
/// the anchor and the offsets within 200 mm of `x0`.
pub fn bounds(
    layout: &Layout,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
) -> (Vec<f64>, Vec<f64>) {
    use super::params::Group;
    let scale = solver_scale(layout, cols);
    let mut lo = Vec::with_capacity(cols.len());
    let mut hi = Vec::with_capacity(cols.len());
    for (&c, &s) in cols.iter().zip(&scale) {
        let info = &layout.params[c];
        let (centre, half) = match info.group {
            Group::Dh if info.is_angle => (nominal[c], 2f64.to_radians()),
            Group::Dh => (nominal[c], 10.0),
            Group::Tool => (nominal[c], 50.0),
            Group::P0 | Group::Offsets => (x0[c], 200.0),
            Group::Gain => (nominal[c], 0.01),
        };
        lo.push(((centre - half - x0[c]) / s).min(0.0));
        hi.push(((centre + half - x0[c]) / s).max(0.0));
    }
    (lo, hi)
}

/// LM with the prior, weighed against the fit's own residual level: the prior's noise
/// figure starts at the configured value and is replaced by the training RMSE until the
/// two agree within 10%, so exact data are fitted exactly and noisy data keep the prior.
fn lm_with_prior(
    model: &CableModel<'_>,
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
    }
    fit
}

/// Re-weightings of the LM prior against the residual level.
const PRIOR_REWEIGHTS: usize = 4;

/// Runs `method` on the training model from `x0` over the free parameters `cols`.
/// `seed` drives the stochastic methods.
pub fn run_method(
    method: Method,
    model: &CableModel<'_>,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
    settings: &MethodSettings,
    seed: u64,
) -> Fit {
    let layout = model.layout;
    let scale = solver_scale(layout, cols);
    let search = |start: &[f64], opts: &BasOptions, quadratic: bool| -> Fit {
        let (lo, hi) = bounds(layout, nominal, start, cols);
        let space = SearchSpace::new(model, start, cols, &scale, lo, hi, settings.coordinates);
        let opts = BasOptions { seed, ..*opts };
        let res = beetle_search(&space, &opts, quadratic);
        Fit {
            x: space.params(&res.best),
            iterations: opts.iterations,
            history: res.history,
        }
    };
    match method {
        Method::Lm => match settings.prior {
            None => levenberg_marquardt(model, x0, cols, &scale, &settings.lm, None),
            Some(p) => lm_with_prior(model, nominal, x0, cols, &scale, &settings.lm, p),
        },
        Method::Ekf => ekf(
            model,
            x0,
            cols,
            &EkfOptions {
                seed,
                ..settings.ekf
            },
        ),
        Method::Bas => search(x0, &settings.bas, false),
        Method::Qibas => search(x0, &settings.qibas, true),
        Method::EkfQibas => {
            let first = ekf(
                model,
                x0,
                cols,
                &EkfOptions {
                    seed,
                    ..settings.ekf
                },
            );
            let second = search(&first.x, &settings.qibas, true);
            let mut history = first.history;
            history.extend_from_slice(&second.history[1..]);
            Fit {
                x: second.x,
                iterations: first.iterations + second.iterations,
                history,
            }
        }
    }
}

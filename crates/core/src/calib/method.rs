//! The identification methods selectable by name (the paper's M1–M12) and their settings.

use super::ParseError;
use super::solve::anneal::SaOptions;
use super::solve::bas::BasOptions;
use super::solve::ekf::EkfOptions;
use super::solve::evolution::{DeOptions, GaOptions};
use super::solve::lm::LmOptions;
use super::solve::particle::PfOptions;
use super::solve::rbf::RbfOptions;
use super::solve::space::Coordinates;
use super::solve::swarm::PsoOptions;

pub use super::prior::PriorSettings;

/// A method name of `calibrate --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Ekf,
    Bas,
    Ukf,
    Pso,
    Rbf,
    Lm,
    De,
    Qibas,
    Ga,
    Sa,
    Pf,
    EkfQibas,
}

impl Method {
    /// Every method in the paper's order M1–M12, which is the order `--method all` runs.
    pub const ALL: [Method; 12] = [
        Method::Ekf,
        Method::Bas,
        Method::Ukf,
        Method::Pso,
        Method::Rbf,
        Method::Lm,
        Method::De,
        Method::Qibas,
        Method::Ga,
        Method::Sa,
        Method::Pf,
        Method::EkfQibas,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Ekf => "ekf",
            Method::Bas => "bas",
            Method::Ukf => "ukf",
            Method::Pso => "pso",
            Method::Rbf => "rbf",
            Method::Lm => "lm",
            Method::De => "de",
            Method::Qibas => "qibas",
            Method::Ga => "ga",
            Method::Sa => "sa",
            Method::Pf => "pf",
            Method::EkfQibas => "ekf-qibas",
        }
    }

    /// The paper's label (M1–M12).
    pub fn label(self) -> String {
        let k = Method::ALL.iter().position(|&m| m == self).unwrap_or(0);
        format!("M{}", k + 1)
    }

    /// Whether the method changes the kinematic parameters (RBF learns an error model).
    pub fn is_kinematic(self) -> bool {
        self != Method::Rbf
    }

    /// Parses a comma-separated list of names, or `all`.
    pub fn parse_list(s: &str) -> Result<Vec<Method>, ParseError> {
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
        let mut seen = Vec::new();
        out.retain(|m| {
            let new = !seen.contains(m);
            seen.push(*m);
            new
        });
        Ok(out)
    }
}

/// Settings of every method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodSettings {
    pub lm: LmOptions,
    /// The EKF's settings: the paper's P0 of 1 mm / 1 mrad where no prior is given, a
    /// static state (Q = 0: the robot does not change between two points; the paper's
    /// process noise let the covariance of poorly excited directions grow until the last
    /// cluster of points pulled the estimate off, worse than the start on some D1
    /// splits) and the start's residual level as the measurement noise.
    pub ekf: EkfOptions,
    /// The UKF's filter settings. Its parameters are truly static (Q = 0) with a 1 mm
    /// measurement sigma: with the EKF's Q, the covariance grows along poorly excited
    /// directions and the unscented mean's curvature term then biases every update.
    pub ukf: EkfOptions,
    pub bas: BasOptions,
    pub qibas: BasOptions,
    pub pso: PsoOptions,
    pub de: DeOptions,
    pub ga: GaOptions,
    pub sa: SaOptions,
    pub pf: PfOptions,
    pub rbf: RbfOptions,
    /// Search coordinates of the derivative-free methods and the particle filter.
    pub coordinates: Coordinates,
    /// Prior toward the nominal robot for the LM fit (`None`: plain least squares).
    pub prior: Option<PriorSettings>,
}

impl Default for MethodSettings {
    fn default() -> Self {
        MethodSettings {
            lm: LmOptions::default(),
            ekf: EkfOptions {
                q: 0.0,
                r_from_start: true,
                ..EkfOptions::default()
            },
            ukf: EkfOptions {
                q: 0.0,
                r: 1e-6,
                ..EkfOptions::default()
            },
            bas: BasOptions {
                iterations: 1500,
                ..BasOptions::default()
            },
            qibas: BasOptions::default(),
            pso: PsoOptions::default(),
            de: DeOptions::default(),
            ga: GaOptions::default(),
            sa: SaOptions::default(),
            pf: PfOptions::default(),
            rbf: RbfOptions::default(),
            coordinates: Coordinates::Whitened,
            prior: Some(PriorSettings::default()),
        }
    }
}

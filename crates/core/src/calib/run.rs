//! Running one method from the "before" starting point: the search space and bounds of the
//! derivative-free methods, and the dispatch by name.

use super::method::{Method, MethodSettings};
use super::params::Layout;
use super::prior::{initial_variances, lm_with_prior};

/// Smallest measurement variance of the EKF, m² (1 µm): exact data would otherwise give a
/// filter that trusts every point infinitely.
const MIN_R: f64 = 1e-12;
use super::residual::MeasurementModel;
use super::solve::Fit;
use super::solve::anneal::anneal;
use super::solve::bas::beetle_search;
use super::solve::ekf::{EkfOptions, ekf};
use super::solve::evolution::{differential_evolution, genetic};
use super::solve::lm::levenberg_marquardt;
use super::solve::particle::particle_filter;
use super::solve::problem::{SearchResult, SpaceSequence};
use super::solve::rbf::{RbfOptions, rbf};
use super::solve::rows::RowModel;
use super::solve::space::SearchSpace;
use super::solve::swarm::pso;
use super::solve::ukf::ukf;
use super::spec::Centre;

/// Box bounds of the free parameters (solver units, relative to `x0`): DH lengths within
/// 10 mm and DH angles within 2 degrees of `nominal`, the tool within 50 mm of `nominal`,
/// the anchor and the offsets within 200 mm of `x0`, the gain within 1%, joint harmonics
/// within 2 degrees and compliances within 2 degrees per metre of lever arm; a tracker's
/// setup within 50 mm and 2 degrees of `x0`, the target's turn within 5 degrees of `nominal`.
pub fn bounds(
    layout: &Layout,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
) -> (Vec<f64>, Vec<f64>) {
    let scale = layout.solver_scale(cols);
    let mut lo = Vec::with_capacity(cols.len());
    let mut hi = Vec::with_capacity(cols.len());
    for (&c, &s) in cols.iter().zip(&scale) {
        let b = layout.params()[c].spec.bound;
        let centre = match b.centre {
            Centre::Nominal => nominal[c],
            Centre::Start => x0[c],
        };
        let half = b.half_width;
        lo.push(((centre - half - x0[c]) / s).min(0.0));
        hi.push(((centre + half - x0[c]) / s).max(0.0));
    }
    (lo, hi)
}

fn from_search(space: &SearchSpace<'_>, res: SearchResult, iterations: usize) -> Fit {
    Fit {
        x: space.params(&res.best),
        iterations,
        history: res.history,
        correction: None,
        prior: None,
    }
}

/// What every method run shares: the training model, the nominal vector that anchors the
/// bounds and the prior, the free columns and their solver units, the settings and the seed.
struct Context<'a> {
    model: &'a MeasurementModel<'a>,
    nominal: &'a [f64],
    cols: &'a [usize],
    scale: Vec<f64>,
    settings: &'a MethodSettings,
    seed: u64,
}

impl Context<'_> {
    /// The derivative-free search space around `start`.
    fn space_at(&self, start: &[f64]) -> SearchSpace<'_> {
        let layout = self.model.layout;
        let (lo, hi) = bounds(layout, self.nominal, start, self.cols);
        let coordinates = self.settings.coordinates;
        SearchSpace::new(
            self.model,
            start,
            self.cols,
            &self.scale,
            lo,
            hi,
            coordinates,
        )
    }

    fn lm(&self, x0: &[f64]) -> Fit {
        let (model, cols, scale, s) = (self.model, self.cols, &self.scale, self.settings);
        match s.prior {
            None => levenberg_marquardt(model, x0, cols, scale, &s.lm, None),
            Some(p) => lm_with_prior(model, self.nominal, x0, cols, scale, &s.lm, p),
        }
    }

    /// The EKF from `x0`, starting from the belief the prior expresses (the same free set
    /// and centre LM uses) with the start's residual level as the measurement noise.
    fn ekf(&self, x0: &[f64]) -> Fit {
        let opts = EkfOptions {
            seed: self.seed,
            ..self.settings.ekf
        };
        let mut opts = opts;
        if opts.r_from_start {
            // The measurement variance is what the start leaves unexplained, in m².
            opts.r = (self.model.cost(x0).sqrt() * 1e-3).powi(2).max(MIN_R);
        }
        let p0 = initial_variances(
            self.settings.prior.as_ref(),
            self.model.layout,
            self.cols,
            opts.p0,
        );
        ekf(self.model, x0, self.cols, &opts, &p0)
    }

    /// A population or trajectory search over the space around `x0`; `search` gives its
    /// result and iteration count.
    fn search(&self, x0: &[f64], search: impl Fn(&SearchSpace) -> (SearchResult, usize)) -> Fit {
        let space = self.space_at(x0);
        let (res, n) = search(&space);
        from_search(&space, res, n)
    }

    fn particle_filter(&self, x0: &[f64]) -> Fit {
        let space = self.space_at(x0);
        let seq = SpaceSequence {
            space: &space,
            model: self.model,
        };
        let pf = &self.settings.pf;
        let (w, history) = particle_filter(&seq, &pf.with_seed(self.seed));
        Fit {
            x: space.params(&w),
            iterations: pf.passes,
            history,
            correction: None,
            prior: None,
        }
    }

    /// The paper's EKF-QIBAS: the EKF's estimate refined by QIBAS around it.
    fn ekf_qibas(&self, x0: &[f64]) -> Fit {
        let first = self.ekf(x0);
        let q = &self.settings.qibas;
        let second = self.search(&first.x, |sp| {
            (
                beetle_search(sp, &q.with_seed(self.seed), true),
                q.iterations,
            )
        });
        let mut history = first.history;
        history.extend_from_slice(&second.history[1..]);
        Fit {
            x: second.x,
            iterations: first.iterations + second.iterations,
            history,
            correction: None,
            prior: None,
        }
    }
}

/// Runs `method` on the training model from `x0` over the free parameters `cols`.
/// `seed` drives the stochastic methods.
pub fn run_method(
    method: Method,
    model: &MeasurementModel<'_>,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
    settings: &MethodSettings,
    seed: u64,
) -> Fit {
    let scale = model.layout.solver_scale(cols);
    let c = Context {
        model,
        nominal,
        cols,
        scale,
        settings,
        seed,
    };
    let s = settings;
    match method {
        Method::Lm => c.lm(x0),
        Method::Ekf => c.ekf(x0),
        Method::Ukf => ukf(model, x0, cols, &EkfOptions { seed, ..s.ukf }),
        Method::Rbf => rbf(model, x0, &RbfOptions { seed, ..s.rbf }),
        Method::Pf => c.particle_filter(x0),
        Method::EkfQibas => c.ekf_qibas(x0),
        Method::Bas => c.search(x0, |sp| {
            (
                beetle_search(sp, &s.bas.with_seed(seed), false),
                s.bas.iterations,
            )
        }),
        Method::Qibas => c.search(x0, |sp| {
            (
                beetle_search(sp, &s.qibas.with_seed(seed), true),
                s.qibas.iterations,
            )
        }),
        Method::Pso => c.search(x0, |sp| (pso(sp, &s.pso.with_seed(seed)), s.pso.iterations)),
        Method::De => c.search(x0, |sp| {
            (
                differential_evolution(sp, &s.de.with_seed(seed)),
                s.de.generations,
            )
        }),
        Method::Ga => c.search(x0, |sp| {
            (genetic(sp, &s.ga.with_seed(seed)), s.ga.generations)
        }),
        Method::Sa => c.search(x0, |sp| {
            (anneal(sp, &s.sa.with_seed(seed)), s.sa.iterations)
        }),
    }
}

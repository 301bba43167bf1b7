//! Running one method from the "before" starting point: the search space and bounds of the
//! derivative-free methods, and the dispatch by name.

use super::method::{Method, MethodSettings};
use super::params::{Group, Layout};
use super::prior::lm_with_prior;
use super::residual::CableModel;
use super::solve::anneal::anneal;
use super::solve::bas::beetle_search;
use super::solve::ekf::{EkfOptions, ekf};
use super::solve::evolution::{differential_evolution, genetic};
use super::solve::lm::levenberg_marquardt;
use super::solve::particle::particle_filter;
use super::solve::problem::{SearchResult, SpaceSequence};
use super::solve::rbf::{RbfOptions, rbf};
use super::solve::space::SearchSpace;
use super::solve::swarm::pso;
use super::solve::ukf::ukf;
use super::solve::{Fit, solver_scale};

/// Box bounds of the free parameters (solver units, relative to `x0`): DH lengths within
/// 10 mm and DH angles within 2 degrees of `nominal`, the tool within 50 mm of `nominal`,
/// the anchor and the offsets within 200 mm of `x0`, the gain within 1%, joint harmonics
/// within 2 degrees and compliances within 2 degrees per metre of lever arm.
pub fn bounds(
    layout: &Layout,
    nominal: &[f64],
    x0: &[f64],
    cols: &[usize],
) -> (Vec<f64>, Vec<f64>) {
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
            Group::Compliance | Group::Harmonic => (nominal[c], 2f64.to_radians()),
        };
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
    let space_at = |start: &[f64]| {
        let (lo, hi) = bounds(layout, nominal, start, cols);
        SearchSpace::new(model, start, cols, &scale, lo, hi, settings.coordinates)
    };
    let ekf_opts = EkfOptions {
        seed,
        ..settings.ekf
    };
    let s = settings;
    match method {
        Method::Lm => match s.prior {
            None => levenberg_marquardt(model, x0, cols, &scale, &s.lm, None),
            Some(p) => lm_with_prior(model, nominal, x0, cols, &scale, &s.lm, p),
        },
        Method::Ekf => ekf(model, x0, cols, &ekf_opts),
        Method::Ukf => ukf(model, x0, cols, &EkfOptions { seed, ..s.ukf }),
        Method::Rbf => rbf(model, x0, &RbfOptions { seed, ..s.rbf }),
        Method::Bas | Method::Qibas | Method::Pso | Method::De | Method::Ga | Method::Sa => {
            let space = space_at(x0);
            let (res, n) = match method {
                Method::Bas => (
                    beetle_search(&space, &s.bas.with_seed(seed), false),
                    s.bas.iterations,
                ),
                Method::Qibas => (
                    beetle_search(&space, &s.qibas.with_seed(seed), true),
                    s.qibas.iterations,
                ),
                Method::Pso => (pso(&space, &s.pso.with_seed(seed)), s.pso.iterations),
                Method::De => (
                    differential_evolution(&space, &s.de.with_seed(seed)),
                    s.de.generations,
                ),
                Method::Ga => (genetic(&space, &s.ga.with_seed(seed)), s.ga.generations),
                _ => (anneal(&space, &s.sa.with_seed(seed)), s.sa.iterations),
            };
            from_search(&space, res, n)
        }
        Method::Pf => {
            let space = space_at(x0);
            let seq = SpaceSequence {
                space: &space,
                model,
            };
            let (w, history) = particle_filter(&seq, &s.pf.with_seed(seed));
            Fit {
                x: space.params(&w),
                iterations: s.pf.passes,
                history,
                correction: None,
                prior: None,
            }
        }
        Method::EkfQibas => {
            let first = ekf(model, x0, cols, &ekf_opts);
            let space = space_at(&first.x);
            let second = from_search(
                &space,
                beetle_search(&space, &s.qibas.with_seed(seed), true),
                s.qibas.iterations,
            );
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
}

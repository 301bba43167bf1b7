//! Simulated annealing (the paper's M10): one point, Gaussian proposals whose size shrinks
//! with the temperature, Metropolis acceptance, geometric cooling; the best point seen is
//! returned.

use super::problem::{Best, Objective, SearchResult, natural_unit};
use cablecal_model::rng::Rng;

/// Settings of SA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaOptions {
    pub iterations: usize,
    /// Initial temperature as a fraction of the starting cost.
    pub temperature: f64,
    /// Cooling factor per iteration.
    pub cooling: f64,
    /// Initial proposal standard deviation per coordinate, in natural units.
    pub step: f64,
    pub seed: u64,
}

impl Default for SaOptions {
    fn default() -> Self {
        SaOptions {
            iterations: 4000,
            temperature: 0.1,
            cooling: 0.998,
            step: 0.5,
            seed: 1,
        }
    }
}

/// Runs SA from the origin.
pub fn anneal(objective: &impl Objective, opts: &SaOptions) -> SearchResult {
    let dim = objective.dim();
    let mut rng = Rng::new(opts.seed);
    let mut best = Best::at_origin(objective);
    if dim == 0 {
        return best.finish();
    }
    let unit = natural_unit(objective);
    let t0 = (opts.temperature * best.cost).max(f64::MIN_POSITIVE);
    let mut t = t0;
    let mut x = vec![0.0; dim];
    let mut f = best.cost;
    for _ in 0..opts.iterations {
        // Proposals shrink with the square root of the temperature, as the accepted
        // cost increases do.
        let sigma = opts.step * unit * (t / t0).sqrt();
        let cand: Vec<f64> = x.iter().map(|v| v + sigma * rng.normal()).collect();
        let cand = objective.project(&cand);
        let fc = objective.cost(&cand);
        if fc <= f || rng.uniform() < (-(fc - f) / t).exp() {
            x = cand;
            f = fc;
            best.offer(&x, f);
        }
        t *= opts.cooling;
        best.record();
    }
    best.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::solve::problem::testing::Bowl;

    #[test]
    fn settles_near_the_centre_of_a_bowl() {
        let bowl = Bowl::new(vec![0.6, -0.3, 0.4]);
        let start = bowl.distance(&[0.0; 3]);
        let res = anneal(&bowl, &SaOptions::default());
        assert!(bowl.distance(&res.best) < 0.05 * start, "{:?}", res.best);
    }
}

//! Particle swarm optimisation (the paper's M4): global-best PSO with Clerc's constriction
//! coefficients, particles started around the origin, positions projected onto the bounds.

use super::problem::{Best, Objective, SearchResult, natural_unit, population};
use cablecal_model::rng::Rng;

/// Settings of PSO.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsoOptions {
    pub particles: usize,
    pub iterations: usize,
    /// Inertia weight.
    pub inertia: f64,
    /// Attraction to each particle's own best and to the swarm's best.
    pub cognitive: f64,
    pub social: f64,
    /// Initial spread of the swarm, in natural units (see `natural_unit`).
    pub spread: f64,
    pub seed: u64,
}

impl Default for PsoOptions {
    fn default() -> Self {
        PsoOptions {
            particles: 30,
            iterations: 200,
            inertia: 0.7298,
            cognitive: 1.49618,
            social: 1.49618,
            spread: 1.0,
            seed: 1,
        }
    }
}

/// Runs PSO from the origin.
pub fn pso(objective: &impl Objective, opts: &PsoOptions) -> SearchResult {
    let dim = objective.dim();
    let mut rng = Rng::new(opts.seed);
    let mut best = Best::at_origin(objective);
    if dim == 0 || opts.particles == 0 {
        return best.finish();
    }
    let unit = natural_unit(objective);
    let spread = opts.spread * unit;
    let vmax = 4.0 * spread;
    let mut x = population(objective, opts.particles, spread, &mut rng);
    let mut v = vec![vec![0.0; dim]; opts.particles];
    let mut own: Vec<(Vec<f64>, f64)> = x.iter().map(|p| (p.clone(), objective.cost(p))).collect();
    for (p, f) in &own {
        best.offer(p, *f);
    }
    for _ in 0..opts.iterations {
        let global = best.point.clone();
        for i in 0..opts.particles {
            for d in 0..dim {
                let r1 = rng.uniform();
                let r2 = rng.uniform();
                let vel = opts.inertia * v[i][d]
                    + opts.cognitive * r1 * (own[i].0[d] - x[i][d])
                    + opts.social * r2 * (global[d] - x[i][d]);
                v[i][d] = vel.clamp(-vmax, vmax);
            }
            let moved: Vec<f64> = (0..dim).map(|d| x[i][d] + v[i][d]).collect();
            x[i] = objective.project(&moved);
            let f = objective.cost(&x[i]);
            if f < own[i].1 {
                own[i] = (x[i].clone(), f);
            }
            best.offer(&x[i], f);
        }
        best.record();
    }
    best.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::solve::problem::testing::Bowl;

    #[test]
    fn finds_the_centre_of_a_bowl() {
        let bowl = Bowl::new(vec![0.7, -0.4, 0.2, 0.5]);
        let res = pso(&bowl, &PsoOptions::default());
        assert!(bowl.distance(&res.best) < 1e-3, "{:?}", res.best);
        let again = pso(&bowl, &PsoOptions::default());
        assert_eq!(res.best, again.best, "seeded runs repeat exactly");
    }
}

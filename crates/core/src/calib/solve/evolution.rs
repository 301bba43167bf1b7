//! Evolutionary searches: differential evolution (the paper's M7, DE/rand/1/bin) and a
//! real-coded genetic algorithm (M9: tournament selection, BLX-alpha crossover, Gaussian
//! mutation, elitism). Both start from a population around the origin and project every
//! candidate onto the bounds.

use super::problem::{Best, Objective, SearchResult, natural_unit, population};
use cablecal_model::rng::Rng;

/// Settings of DE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeOptions {
    pub population: usize,
    pub generations: usize,
    /// Differential weight F.
    pub weight: f64,
    /// Crossover rate CR.
    pub crossover: f64,
    /// Initial spread, in natural units.
    pub spread: f64,
    pub seed: u64,
}

impl Default for DeOptions {
    fn default() -> Self {
        DeOptions {
            population: 30,
            generations: 200,
            weight: 0.5,
            crossover: 0.9,
            spread: 1.0,
            seed: 1,
        }
    }
}

/// Three distinct indices in 0..n, all different from `not`.
fn three_others(rng: &mut Rng, n: usize, not: usize) -> [usize; 3] {
    let mut out = [usize::MAX; 3];
    let mut k = 0;
    while k < 3 {
        let c = rng.below(n);
        if c != not && !out[..k].contains(&c) {
            out[k] = c;
            k += 1;
        }
    }
    out
}

/// Runs DE/rand/1/bin from the origin.
pub fn differential_evolution(objective: &impl Objective, opts: &DeOptions) -> SearchResult {
    let dim = objective.dim();
    let mut rng = Rng::new(opts.seed);
    let mut best = Best::at_origin(objective);
    let n = opts.population;
    if dim == 0 || n < 4 {
        return best.finish();
    }
    let spread = opts.spread * natural_unit(objective);
    let mut pop = population(objective, n, spread, &mut rng);
    let mut cost: Vec<f64> = pop.iter().map(|p| objective.cost(p)).collect();
    for (p, &f) in pop.iter().zip(&cost) {
        best.offer(p, f);
    }
    for _ in 0..opts.generations {
        for i in 0..n {
            let [a, b, c] = three_others(&mut rng, n, i);
            let forced = rng.below(dim);
            let trial: Vec<f64> = (0..dim)
                .map(|d| {
                    if d == forced || rng.uniform() < opts.crossover {
                        pop[a][d] + opts.weight * (pop[b][d] - pop[c][d])
                    } else {
                        pop[i][d]
                    }
                })
                .collect();
            let trial = objective.project(&trial);
            let f = objective.cost(&trial);
            if f <= cost[i] {
                best.offer(&trial, f);
                pop[i] = trial;
                cost[i] = f;
            }
        }
        best.record();
    }
    best.finish()
}

/// Settings of the genetic algorithm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaOptions {
    pub population: usize,
    pub generations: usize,
    pub crossover_rate: f64,
    /// BLX-alpha: children are drawn from the parents' interval widened by alpha each side.
    pub blend: f64,
    /// Per-gene mutation probability (0 means 1/dim).
    pub mutation_rate: f64,
    /// Mutation standard deviation at the start, in natural units; it falls linearly to a
    /// hundredth of that over the generations.
    pub mutation_scale: f64,
    pub elites: usize,
    pub spread: f64,
    pub seed: u64,
}

impl Default for GaOptions {
    fn default() -> Self {
        GaOptions {
            population: 40,
            generations: 150,
            crossover_rate: 0.9,
            blend: 0.5,
            mutation_rate: 0.0,
            mutation_scale: 0.5,
            elites: 2,
            spread: 1.0,
            seed: 1,
        }
    }
}

/// A child of parents `a` and `b`: a blend crossover with probability
/// `opts.crossover_rate` (else `a`'s genes), each gene then mutated with probability
/// `p_mut` by a normal step of `sigma`.
fn offspring(
    (a, b): (&[f64], &[f64]),
    opts: &GaOptions,
    (p_mut, sigma): (f64, f64),
    rng: &mut Rng,
) -> Vec<f64> {
    let crossing = rng.uniform() < opts.crossover_rate;
    a.iter()
        .zip(b)
        .map(|(&a, &b)| {
            let mut v = if crossing {
                let (lo, hi) = (a.min(b), a.max(b));
                let ext = opts.blend * (hi - lo);
                rng.range(lo - ext, hi + ext)
            } else {
                a
            };
            if rng.uniform() < p_mut {
                v += sigma * rng.normal();
            }
            v
        })
        .collect()
}

/// Runs the genetic algorithm from the origin.
pub fn genetic(objective: &impl Objective, opts: &GaOptions) -> SearchResult {
    let dim = objective.dim();
    let mut rng = Rng::new(opts.seed);
    let mut best = Best::at_origin(objective);
    let n = opts.population;
    if dim == 0 || n < 2 {
        return best.finish();
    }
    let unit = natural_unit(objective);
    let mut pop = population(objective, n, opts.spread * unit, &mut rng);
    let mut cost: Vec<f64> = pop.iter().map(|p| objective.cost(p)).collect();
    for (p, &f) in pop.iter().zip(&cost) {
        best.offer(p, f);
    }
    let p_mut = if opts.mutation_rate > 0.0 {
        opts.mutation_rate
    } else {
        1.0 / dim as f64
    };
    for g in 0..opts.generations {
        let sigma =
            opts.mutation_scale * unit * (1.0 - 0.99 * g as f64 / opts.generations.max(1) as f64);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| cost[a].total_cmp(&cost[b]));
        let mut next: Vec<Vec<f64>> = order
            .iter()
            .take(opts.elites.min(n))
            .map(|&i| pop[i].clone())
            .collect();
        let tournament = |rng: &mut Rng| {
            let (a, b) = (rng.below(n), rng.below(n));
            if cost[a] <= cost[b] { a } else { b }
        };
        while next.len() < n {
            let (pa, pb) = (tournament(&mut rng), tournament(&mut rng));
            let child = offspring((&pop[pa], &pop[pb]), opts, (p_mut, sigma), &mut rng);
            next.push(objective.project(&child));
        }
        pop = next;
        cost = pop.iter().map(|p| objective.cost(p)).collect();
        for (p, &f) in pop.iter().zip(&cost) {
            best.offer(p, f);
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
    fn de_finds_the_centre_of_a_bowl() {
        let bowl = Bowl::new(vec![0.7, -0.4, 0.2, 0.5, -0.3]);
        let res = differential_evolution(&bowl, &DeOptions::default());
        assert!(bowl.distance(&res.best) < 1e-3, "{:?}", res.best);
    }

    #[test]
    fn ga_gets_close_to_the_centre_of_a_bowl() {
        let bowl = Bowl::new(vec![0.7, -0.4, 0.2, 0.5, -0.3]);
        let start = bowl.distance(&[0.0; 5]);
        let res = genetic(&bowl, &GaOptions::default());
        assert!(bowl.distance(&res.best) < 0.05 * start, "{:?}", res.best);
        assert!(res.history.windows(2).all(|w| w[1] <= w[0]));
    }

    #[test]
    fn both_respect_bounds() {
        let mut bowl = Bowl::new(vec![3.0, -3.0]);
        bowl.bound = Some(1.0);
        for res in [
            differential_evolution(&bowl, &DeOptions::default()),
            genetic(&bowl, &GaOptions::default()),
        ] {
            assert!(res.best.iter().all(|v| v.abs() <= 1.0), "{:?}", res.best);
            assert!((res.best[0] - 1.0).abs() < 0.02, "{:?}", res.best);
        }
    }
}

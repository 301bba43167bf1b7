//! A regularised particle filter over the parameters (the paper's M11, after Du & Zhang):
//! particles drawn around the start, weighted by the Gaussian likelihood of batches of
//! measurements, resampled systematically when the effective sample size halves, and
//! roughened with a small Gaussian jitter after each resampling so that the cloud does not
//! collapse onto a few points. The estimate is the weighted mean after each pass.
//!
//! The likelihood's variance is the mean squared residual of the current estimate, taken at
//! the start of each pass: the filter sharpens as the fit improves, and the weights never
//! degenerate on the first batch.

use super::problem::Sequential;
use cablecal_model::rng::Rng;

/// Settings of the particle filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PfOptions {
    pub particles: usize,
    /// Passes over the training points.
    pub passes: usize,
    /// Measurements per likelihood update.
    pub batch: usize,
    /// Initial spread of the particles, in units of `RMSE(0) / sqrt(dim)`.
    pub spread: f64,
    /// Roughening constant K (jitter sigma = K * spread of the cloud * N^(-1/dim)).
    pub roughening: f64,
    pub seed: u64,
}

impl Default for PfOptions {
    fn default() -> Self {
        PfOptions {
            particles: 300,
            passes: 8,
            batch: 8,
            spread: 1.0,
            roughening: 0.2,
            seed: 1,
        }
    }
}

fn weighted_mean(particles: &[Vec<f64>], w: &[f64]) -> Vec<f64> {
    let dim = particles[0].len();
    let mut m = vec![0.0; dim];
    for (p, &wi) in particles.iter().zip(w) {
        for d in 0..dim {
            m[d] += wi * p[d];
        }
    }
    m
}

/// Systematic resampling: indices of the particles kept.
fn systematic(w: &[f64], rng: &mut Rng) -> Vec<usize> {
    let n = w.len();
    let u0 = rng.uniform() / n as f64;
    let mut out = Vec::with_capacity(n);
    let mut cum = w[0];
    let mut i = 0;
    for k in 0..n {
        let u = u0 + k as f64 / n as f64;
        while u > cum && i + 1 < n {
            i += 1;
            cum += w[i];
        }
        out.push(i);
    }
    out
}

/// Draws a new set of particles from `particles` by their `weights` (systematic
/// resampling), each moved by a normal jitter of `roughening` times the weighted spread
/// of its coordinate times `shrink`, and projected onto the feasible states.
fn resample(
    problem: &impl Sequential,
    particles: &[Vec<f64>],
    weights: &[f64],
    (roughening, shrink): (f64, f64),
    rng: &mut Rng,
) -> Vec<Vec<f64>> {
    let dim = problem.dim();
    let mean = weighted_mean(particles, weights);
    let sd: Vec<f64> = (0..dim)
        .map(|d| {
            particles
                .iter()
                .zip(weights)
                .map(|(p, w)| w * (p[d] - mean[d]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    systematic(weights, rng)
        .iter()
        .map(|&k| {
            let jittered: Vec<f64> = (0..dim)
                .map(|d| particles[k][d] + roughening * sd[d] * shrink * rng.normal())
                .collect();
            problem.project(&jittered)
        })
        .collect()
}

/// `n` particles: the origin, and the others drawn around it with standard deviation
/// `spread` per coordinate, projected onto the feasible states.
fn initial_particles(
    problem: &impl Sequential,
    n: usize,
    spread: f64,
    rng: &mut Rng,
) -> Vec<Vec<f64>> {
    let dim = problem.dim();
    (0..n)
        .map(|j| {
            if j == 0 {
                vec![0.0; dim]
            } else {
                problem.project(&(0..dim).map(|_| spread * rng.normal()).collect::<Vec<_>>())
            }
        })
        .collect()
}

/// The particles' weights after the rows `batch` (Gaussian likelihood of `variance`),
/// normalised; `r` is room for the batch's residuals.
fn updated_weights(
    problem: &impl Sequential,
    (particles, weights): (&[Vec<f64>], &[f64]),
    batch: &[usize],
    r: &mut [f64],
    variance: f64,
) -> Vec<f64> {
    let mut logw: Vec<f64> = particles
        .iter()
        .zip(weights)
        .map(|(p, &w)| {
            problem.residuals(p, batch, r);
            w.max(f64::MIN_POSITIVE).ln() - r.iter().map(|v| v * v).sum::<f64>() / (2.0 * variance)
        })
        .collect();
    let top = logw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    logw.iter_mut().for_each(|v| *v = (*v - top).exp());
    let total: f64 = logw.iter().sum();
    logw.iter().map(|v| v / total).collect()
}

/// Runs the filter from `z = 0`; returns the estimate and the RMSE history.
pub fn particle_filter(problem: &impl Sequential, opts: &PfOptions) -> (Vec<f64>, Vec<f64>) {
    let dim = problem.dim();
    let origin = vec![0.0; dim];
    let mut history = vec![problem.report_rmse(&origin)];
    let n = opts.particles.max(2);
    if dim == 0 || problem.is_empty() {
        return (origin, history);
    }
    let mut rng = Rng::new(opts.seed);
    let unit = history[0] / (dim as f64).sqrt();
    let mut particles = initial_particles(problem, n, opts.spread * unit, &mut rng);
    let mut weights = vec![1.0 / n as f64; n];
    let mut estimate = origin;
    // Whole measurements (a tracker's point is several rows) in batches of about
    // `opts.batch` rows; a measurement's rows next to each other are computed together.
    let m = problem.rows_per_measurement().max(1);
    let mut order: Vec<usize> = (0..problem.len() / m).collect();
    let per_batch = (opts.batch / m).max(1);
    let mut rows = Vec::with_capacity(per_batch * m);
    let mut residuals = vec![0.0; per_batch * m];
    let shrink = (n as f64).powf(-1.0 / dim as f64);
    for _ in 0..opts.passes {
        let variance = problem.report_rmse(&estimate).powi(2).max(1e-18);
        rng.shuffle(&mut order);
        for measurements in order.chunks(per_batch) {
            rows.clear();
            rows.extend(measurements.iter().flat_map(|&g| g * m..(g + 1) * m));
            let batch = rows.as_slice();
            let r = &mut residuals[..batch.len()];
            weights = updated_weights(problem, (&particles, &weights), batch, r, variance);
            let ess = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
            if ess < 0.5 * n as f64 {
                particles = resample(
                    problem,
                    &particles,
                    &weights,
                    (opts.roughening, shrink),
                    &mut rng,
                );
                weights = vec![1.0 / n as f64; n];
            }
        }
        estimate = problem.project(&weighted_mean(&particles, &weights));
        history.push(problem.report_rmse(&estimate));
    }
    (estimate, history)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::solve::problem::testing::Linear;

    #[test]
    fn estimates_a_small_linear_problem() {
        let truth = [0.4, -0.3];
        // One row per measurement, and three (a tracker's point).
        for problem in [Linear::new(&truth, 40), Linear::grouped(&truth, 42, 3)] {
            let start = problem.report_rmse(&[0.0, 0.0]);
            let opts = PfOptions {
                particles: 500,
                passes: 10,
                spread: 2.0,
                ..PfOptions::default()
            };
            let (z, history) = particle_filter(&problem, &opts);
            let err = ((z[0] - truth[0]).powi(2) + (z[1] - truth[1]).powi(2)).sqrt();
            assert!(err < 0.05, "{} per: {z:?}", problem.per);
            assert!(*history.last().unwrap() < 0.1 * start);
        }
    }
}

//! Beetle antennae search (equations 13–18) and its quadratic-interpolation variant QIBAS
//! (equations 19–24), minimising the objective of equation (5) in a bounded search space.
//!
//! Each iteration draws a random unit direction b (equation 14, uniform components),
//! senses the cost at the two antennae `w +- m b` (15), and steps `delta` toward the
//! antenna with the lower cost (13, with the sign written for minimisation) before the
//! projection onto the bounds (17). QIBAS also fits, per coordinate, the parabola through
//! the left antenna, the right antenna and the best point so far (23) and evaluates its
//! vertex (24); the better of the BAS step and the vertex becomes the new position, and the
//! best point is updated after that (Algorithm 1, lines 24–37). Step and antenna length
//! decay as in (16). All randomness comes from the seed.

use super::space::SearchSpace;
use crate::calib::rng::Rng;

/// Settings of BAS and QIBAS. Step and antenna lengths are given in units of
/// `RMSE_start / sqrt(dim)` (in whitened coordinates one unit of the search space is one
/// millimetre of RMSE, and a random direction sees about 1/sqrt(dim) of the distance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BasOptions {
    pub iterations: usize,
    /// Initial step delta.
    pub step: f64,
    /// Initial antenna length m.
    pub antenna: f64,
    /// Step decay mu and floor delta_0 of equation (16) (floor as a fraction of `step`).
    pub step_decay: f64,
    pub step_floor: f64,
    /// Antenna decay tau and floor m_0 of equation (16) (floor as a fraction of `antenna`).
    pub antenna_decay: f64,
    pub antenna_floor: f64,
    /// Small positive v0 added to the denominator of equation (24).
    pub v0: f64,
    pub seed: u64,
}

impl Default for BasOptions {
    fn default() -> Self {
        BasOptions {
            iterations: 600,
            step: 0.5,
            antenna: 0.5,
            step_decay: 0.99,
            step_floor: 1e-3,
            antenna_decay: 0.99,
            antenna_floor: 1e-3,
            v0: 1e-12,
            seed: 1,
        }
    }
}

/// Result of a search: best point, its cost and the RMSE history (start, then per iteration).
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    pub best: Vec<f64>,
    pub best_cost: f64,
    pub history: Vec<f64>,
}

/// Vertex of the parabola through (x1, f1), (x2, f2), (x3, f3): equation (24).
pub fn parabola_vertex(
    x1: f64,
    x2: f64,
    x3: f64,
    f1: f64,
    f2: f64,
    f3: f64,
    v0: f64,
) -> Option<f64> {
    let num = (x1 * x1 - x3 * x3) * f2 + (x3 * x3 - x2 * x2) * f1 + (x2 * x2 - x1 * x1) * f3;
    let den = 2.0 * ((x1 - x3) * f2 + (x3 - x2) * f1 + (x2 - x1) * f3);
    // Leading coefficient of the interpolating parabola: the vertex is a minimum only when
    // it is positive; coincident abscissae give no parabola at all.
    let (d12, d13, d23) = (x1 - x2, x1 - x3, x2 - x3);
    if d12 == 0.0 || d13 == 0.0 || d23 == 0.0 {
        return None;
    }
    let c2 = f1 / (d12 * d13) - f2 / (d12 * d23) + f3 / (d13 * d23);
    if c2.is_nan() || c2 <= 0.0 {
        return None;
    }
    let v = num / (den + v0.copysign(den));
    v.is_finite().then_some(v)
}

/// Runs BAS (`quadratic = false`) or QIBAS (`quadratic = true`) from `w = 0`.
pub fn beetle_search(space: &SearchSpace<'_>, opts: &BasOptions, quadratic: bool) -> SearchResult {
    let dim = space.dim();
    let mut rng = Rng::new(opts.seed);
    let mut w = vec![0.0; dim];
    let f = space.cost(&w);
    let mut best = w.clone();
    let mut best_cost = f;
    let mut history = vec![f.sqrt()];
    if dim == 0 {
        return SearchResult {
            best,
            best_cost,
            history,
        };
    }
    // A random unit direction meets the way to the optimum at about 1/sqrt(dim) of its
    // length, so the initial step is scaled by that.
    let unit = f.sqrt().max(1e-9) / (dim as f64).sqrt();
    let mut delta = opts.step * unit;
    let mut m = opts.antenna * unit;
    let delta_floor = opts.step_floor * delta;
    let m_floor = opts.antenna_floor * m;
    let mut b = vec![0.0; dim];
    let mut wl = vec![0.0; dim];
    let mut wr = vec![0.0; dim];
    for _ in 0..opts.iterations {
        loop {
            b.iter_mut().for_each(|v| *v = rng.range(-1.0, 1.0));
            let norm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm > 1e-12 {
                b.iter_mut().for_each(|v| *v /= norm);
                break;
            }
        }
        // The antennae sense inside the feasible set, so every cost seen belongs to a
        // point the search could return.
        for i in 0..dim {
            wr[i] = w[i] + m * b[i];
            wl[i] = w[i] - m * b[i];
        }
        wr = space.project(&wr);
        wl = space.project(&wl);
        let (fr, fl) = (space.cost(&wr), space.cost(&wl));
        let sign = (fr - fl).signum();
        let stepped: Vec<f64> = (0..dim).map(|i| w[i] - delta * b[i] * sign).collect();
        let mut next = space.project(&stepped);
        let mut f_next = space.cost(&next);
        if quadratic {
            let vertex: Vec<f64> = (0..dim)
                .map(|i| {
                    parabola_vertex(wl[i], wr[i], best[i], fl, fr, best_cost, opts.v0)
                        .unwrap_or(next[i])
                })
                .collect();
            let vertex = space.project(&vertex);
            let f_vertex = space.cost(&vertex);
            if f_vertex < f_next {
                next = vertex;
                f_next = f_vertex;
            }
        }
        // The antennae are points of the search too: keep whichever sensed the lowest cost.
        for (cand, fc) in [(&next, f_next), (&wl, fl), (&wr, fr)] {
            if fc < best_cost {
                best_cost = fc;
                best.copy_from_slice(cand);
            }
        }
        w = next;
        delta = opts.step_decay * delta + delta_floor * (1.0 - opts.step_decay);
        m = opts.antenna_decay * m + m_floor * (1.0 - opts.antenna_decay);
        history.push(best_cost.sqrt());
    }
    SearchResult {
        best,
        best_cost,
        history,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertex_of_a_known_parabola() {
        // f = (x - 2)^2 + 1 through x = 0, 1, 5.
        let f = |x: f64| (x - 2.0) * (x - 2.0) + 1.0;
        let v = parabola_vertex(0.0, 1.0, 5.0, f(0.0), f(1.0), f(5.0), 1e-12).unwrap();
        assert!((v - 2.0).abs() < 1e-9, "{v}");
        // A concave triple gives no vertex.
        assert!(parabola_vertex(0.0, 1.0, 2.0, 0.0, 1.0, 0.0, 1e-12).is_none());
        // Coincident points give no vertex.
        assert!(parabola_vertex(1.0, 1.0, 1.0, 1.0, 2.0, 3.0, 1e-12).is_none());
    }
}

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

use super::problem::{Best, Objective, SearchResult, natural_unit};
use cablecal_model::rng::Rng;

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

/// Runs BAS (`quadratic = false`) or QIBAS (`quadratic = true`) from the origin.
pub fn beetle_search(space: &impl Objective, opts: &BasOptions, quadratic: bool) -> SearchResult {
    let dim = space.dim();
    let mut rng = Rng::new(opts.seed);
    let mut best = Best::at_origin(space);
    if dim == 0 {
        return best.finish();
    }
    let mut w = vec![0.0; dim];
    let unit = natural_unit(space);
    let mut delta = opts.step * unit;
    let mut m = opts.antenna * unit;
    let delta_floor = opts.step_floor * delta;
    let m_floor = opts.antenna_floor * m;
    let mut b = vec![0.0; dim];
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
        let wr = space.project(&(0..dim).map(|i| w[i] + m * b[i]).collect::<Vec<_>>());
        let wl = space.project(&(0..dim).map(|i| w[i] - m * b[i]).collect::<Vec<_>>());
        let (fr, fl) = (space.cost(&wr), space.cost(&wl));
        let sign = (fr - fl).signum();
        let stepped: Vec<f64> = (0..dim).map(|i| w[i] - delta * b[i] * sign).collect();
        let mut next = space.project(&stepped);
        let mut f_next = space.cost(&next);
        if quadratic {
            let vertex: Vec<f64> = (0..dim)
                .map(|i| {
                    parabola_vertex(wl[i], wr[i], best.point[i], fl, fr, best.cost, opts.v0)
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
        best.offer(&next, f_next);
        best.offer(&wl, fl);
        best.offer(&wr, fr);
        w = next;
        delta = opts.step_decay * delta + delta_floor * (1.0 - opts.step_decay);
        m = opts.antenna_decay * m + m_floor * (1.0 - opts.antenna_decay);
        best.record();
    }
    best.finish()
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

    #[test]
    fn bas_and_qibas_descend_a_quadratic_bowl() {
        use crate::calib::solve::problem::testing::Bowl;
        let bowl = Bowl::new(vec![0.8, -0.5, 0.3, 0.1, -0.2, 0.6]);
        let start = bowl.distance(&[0.0; 6]);
        let bas = beetle_search(
            &bowl,
            &BasOptions {
                iterations: 3000,
                ..BasOptions::default()
            },
            false,
        );
        let qibas = beetle_search(&bowl, &BasOptions::default(), true);
        assert!(
            bowl.distance(&bas.best) < 0.05 * start,
            "BAS ended at {:?}",
            bas.best
        );
        assert!(
            bowl.distance(&qibas.best) < 1e-3 * start,
            "QIBAS ended at {:?}",
            qibas.best
        );
        assert!(
            qibas.history.windows(2).all(|w| w[1] <= w[0]),
            "best-so-far never rises"
        );
    }

    #[test]
    fn bounds_are_respected() {
        use crate::calib::solve::problem::testing::Bowl;
        let mut bowl = Bowl::new(vec![2.0, -2.0, 0.5]);
        bowl.bound = Some(1.0);
        let res = beetle_search(&bowl, &BasOptions::default(), true);
        assert!(res.best.iter().all(|v| v.abs() <= 1.0));
        assert!(
            (res.best[0] - 1.0).abs() < 1e-3 && (res.best[1] + 1.0).abs() < 1e-3,
            "{:?}",
            res.best
        );
    }
}

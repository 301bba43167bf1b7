//! The order a plan's poses are visited in, for the least robot time, and the time a plan
//! is predicted to take. A move between two poses takes as long as the controller's
//! synchronised `MoveAbsJ` would ([`crate::cell::motion::duration`]: the slowest joint by
//! its speed and acceleration sets it); every pose then costs a fixed time to settle and
//! measure. The order is a nearest-neighbour path improved by 2-opt (reversing a stretch
//! of the path whenever that shortens it) and Or-opt (moving a stretch of one to three
//! poses elsewhere), until neither helps.

use crate::cell::motion::{JointLimits, duration};

/// What a plan's robot time is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Per-joint speed and acceleration limits of the moves (one entry: every joint).
    pub limits: Vec<JointLimits>,
    /// Robot time per pose besides its move: the controller's standstill wait, the
    /// daemon's settle check, the measurement window and the command's round trips, s.
    pub per_pose_s: f64,
}

impl Timing {
    /// The robot time of visiting `poses` in order from `start`, s.
    pub fn tour_s(&self, start: &[f64], poses: &[Vec<f64>]) -> f64 {
        let mut at = start;
        let mut total = 0.0;
        for q in poses {
            total += duration(at, q, &self.limits) + self.per_pose_s;
            at = q;
        }
        total
    }
}

/// Move times between every two of `nodes`, s.
struct Times {
    n: usize,
    t: Vec<f64>,
}

impl Times {
    fn of(nodes: &[&[f64]], limits: &[JointLimits]) -> Times {
        let n = nodes.len();
        let mut t = vec![0.0; n * n];
        for a in 0..n {
            for b in a + 1..n {
                let d = duration(nodes[a], nodes[b], limits);
                t[a * n + b] = d;
                t[b * n + a] = d;
            }
        }
        Times { n, t }
    }

    fn get(&self, a: usize, b: usize) -> f64 {
        self.t[a * self.n + b]
    }
}

/// The order (indices into `poses`) that visits them all from `start` in little robot
/// time: nearest neighbour, then 2-opt on the open path (its start fixed).
pub fn order(start: &[f64], poses: &[Vec<f64>], limits: &[JointLimits]) -> Vec<usize> {
    let mut nodes: Vec<&[f64]> = vec![start];
    nodes.extend(poses.iter().map(Vec::as_slice));
    let times = Times::of(&nodes, limits);
    let mut path = nearest_neighbour(&times);
    // Each pass shortens the path or ends the loop; the bound only guards against a cycle
    // of rounding.
    for _ in 0..100 {
        let reversed = two_opt(&times, &mut path);
        if !or_opt(&times, &mut path) && !reversed {
            break;
        }
    }
    path.into_iter().skip(1).map(|node| node - 1).collect()
}

/// The greedy path from node 0 through every node.
fn nearest_neighbour(times: &Times) -> Vec<usize> {
    let mut left: Vec<usize> = (1..times.n).collect();
    let mut path = vec![0];
    while !left.is_empty() {
        let at = *path.last().unwrap_or(&0);
        let (k, _) = left
            .iter()
            .enumerate()
            .map(|(k, &b)| (k, times.get(at, b)))
            .fold((0, f64::MAX), |best, c| if c.1 < best.1 { c } else { best });
        path.push(left.swap_remove(k));
    }
    path
}

/// Reverses stretches `path[i..=j]` (i ≥ 1: the start stays) while one shortens the path;
/// the path is open, so a stretch reaching the end changes one move, not two. Returns
/// whether it changed the path.
fn two_opt(times: &Times, path: &mut [usize]) -> bool {
    let n = path.len();
    let mut changed = false;
    let mut improved = true;
    while improved {
        improved = false;
        for i in 1..n.saturating_sub(1) {
            for j in i + 1..n {
                let (a, b, c) = (path[i - 1], path[i], path[j]);
                let after = path.get(j + 1).copied();
                let old = times.get(a, b) + after.map_or(0.0, |d| times.get(c, d));
                let new = times.get(a, c) + after.map_or(0.0, |d| times.get(b, d));
                if new < old - 1e-9 {
                    path[i..=j].reverse();
                    improved = true;
                    changed = true;
                }
            }
        }
    }
    changed
}

/// The time of the moves into and out of `path[i..i + len]`, and of the move that would
/// replace them if the stretch were taken out.
fn cut_gain(times: &Times, path: &[usize], i: usize, len: usize) -> f64 {
    let (before, first, last) = (path[i - 1], path[i], path[i + len - 1]);
    match path.get(i + len) {
        Some(&after) => {
            times.get(before, first) + times.get(last, after) - times.get(before, after)
        }
        None => times.get(before, first),
    }
}

/// Moves stretches of one to three poses (the start stays) to the place between two
/// others where each costs least, wherever that shortens the path, in one pass; returns
/// whether it moved any.
fn or_opt(times: &Times, path: &mut Vec<usize>) -> bool {
    let n = path.len();
    let mut moved = false;
    for len in 1..=3usize {
        let mut i = 1;
        while i + len <= n {
            if let Some(k) = best_insertion(times, path, i, len) {
                let stretch: Vec<usize> = path.drain(i..i + len).collect();
                let at = if k > i { k + 1 - len } else { k + 1 };
                path.splice(at..at, stretch);
                moved = true;
            }
            i += 1;
        }
    }
    moved
}

/// Where the stretch `path[i..i + len]` is cheaper than where it is: the `k` to insert it
/// after (between `path[k]` and `path[k + 1]`), the cheapest such.
fn best_insertion(times: &Times, path: &[usize], i: usize, len: usize) -> Option<usize> {
    let gain = cut_gain(times, path, i, len);
    let (first, last) = (path[i], path[i + len - 1]);
    let mut best: Option<(usize, f64)> = None;
    for k in (0..path.len()).filter(|&k| k + 1 < i || k >= i + len) {
        let a = path[k];
        let cost = times.get(a, first)
            + path
                .get(k + 1)
                .map_or(0.0, |&b| times.get(last, b) - times.get(a, b));
        if cost < gain - 1e-9 && best.is_none_or(|(_, c)| cost < c) {
            best = Some((k, cost));
        }
    }
    best.map(|(k, _)| k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::rng::Rng;

    const LIM: [JointLimits; 1] = [JointLimits {
        speed: 100.0,
        accel: 400.0,
    }];

    fn random_poses(n: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = Rng::new(seed);
        (0..n)
            .map(|_| (0..6).map(|_| rng.range(-120.0, 120.0)).collect())
            .collect()
    }

    fn nn_order(start: &[f64], poses: &[Vec<f64>]) -> Vec<usize> {
        let mut nodes: Vec<&[f64]> = vec![start];
        nodes.extend(poses.iter().map(Vec::as_slice));
        let times = Times::of(&nodes, &LIM);
        nearest_neighbour(&times)
            .into_iter()
            .skip(1)
            .map(|k| k - 1)
            .collect()
    }

    #[test]
    fn two_opt_beats_nearest_neighbour_and_visits_every_pose_once() {
        let timing = Timing {
            limits: LIM.to_vec(),
            per_pose_s: 0.0,
        };
        let start = vec![0.0; 6];
        for seed in [1, 2, 3] {
            let poses = random_poses(150, seed);
            let visit =
                |o: &[usize]| -> Vec<Vec<f64>> { o.iter().map(|&k| poses[k].clone()).collect() };
            let better = order(&start, &poses, &LIM);
            let mut seen = better.clone();
            seen.sort();
            assert_eq!(seen, (0..150).collect::<Vec<_>>());
            let (nn, opt) = (
                timing.tour_s(&start, &visit(&nn_order(&start, &poses))),
                timing.tour_s(&start, &visit(&better)),
            );
            assert!(
                opt < 0.97 * nn,
                "seed {seed}: 2-opt {opt} s against nearest neighbour {nn} s"
            );
        }
    }

    #[test]
    fn a_tour_costs_its_moves_and_a_fixed_time_per_pose() {
        let timing = Timing {
            limits: LIM.to_vec(),
            per_pose_s: 2.0,
        };
        // 90 deg at 100 deg/s with 0.25 s ramps (1.15 s), then back.
        let poses = vec![vec![90.0], vec![0.0]];
        assert!((timing.tour_s(&[0.0], &poses) - (2.0 * 1.15 + 4.0)).abs() < 1e-12);
        assert_eq!(order(&[0.0], &[], &LIM), Vec::<usize>::new());
        assert_eq!(order(&[0.0], &[vec![5.0]], &LIM), vec![0]);
    }
}

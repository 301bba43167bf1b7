//! Synchronised trapezoidal joint moves, as a controller executes `MoveAbsJ` to a fine
//! point: every joint starts and stops together; the slowest joint (by its speed and
//! acceleration limits) sets the duration, and the others are scaled to it.

/// Limits of one joint: speed (deg/s) and acceleration (deg/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub speed: f64,
    pub accel: f64,
}

/// A move from `from` to `to` (degrees) with a common trapezoidal time law.
#[derive(Debug, Clone, PartialEq)]
pub struct Move {
    from: Vec<f64>,
    to: Vec<f64>,
    /// Acceleration time, constant-speed time, total time (s).
    t_acc: f64,
    t_flat: f64,
    total: f64,
}

/// Duration and acceleration time of a rest-to-rest trapezoid of distance `d`.
fn trapezoid(d: f64, v: f64, a: f64) -> (f64, f64) {
    if d <= 0.0 {
        return (0.0, 0.0);
    }
    let t_acc = v / a;
    if a * t_acc * t_acc >= d {
        // Triangular: the joint never reaches full speed.
        let t = (d / a).sqrt();
        (2.0 * t, t)
    } else {
        (d / v + t_acc, t_acc)
    }
}

/// Limits of joint `k`: its own, else the last given (one entry for every joint).
fn limit_of(limits: &[JointLimits], k: usize) -> JointLimits {
    limits
        .get(k)
        .or(limits.last())
        .copied()
        .unwrap_or(JointLimits {
            speed: 1.0,
            accel: 1.0,
        })
}

/// Duration and acceleration time of the synchronised move: the slowest joint's.
fn slowest(from: &[f64], to: &[f64], limits: &[JointLimits]) -> (f64, f64) {
    let mut total = 0.0;
    let mut t_acc = 0.0;
    for k in 0..from.len().min(to.len()) {
        let l = limit_of(limits, k);
        let (t, ta) = trapezoid((to[k] - from[k]).abs(), l.speed, l.accel);
        if t > total {
            total = t;
            t_acc = ta;
        }
    }
    (total, t_acc)
}

/// How long the move from `from` to `to` takes, s (as [`Move::plan`] would make it).
pub fn duration(from: &[f64], to: &[f64], limits: &[JointLimits]) -> f64 {
    slowest(from, to, limits).0
}

impl Move {
    /// Plans the move; joints without limits (fewer entries in `limits`) use the last one.
    /// The slowest joint sets the duration; its acceleration phase sets everyone's.
    pub fn plan(from: &[f64], to: &[f64], limits: &[JointLimits]) -> Move {
        let (total, t_acc) = slowest(from, to, limits);
        Move {
            from: from.to_vec(),
            to: to.to_vec(),
            t_acc,
            t_flat: (total - 2.0 * t_acc).max(0.0),
            total,
        }
    }

    /// Duration of the move, s.
    pub fn duration(&self) -> f64 {
        self.total
    }

    /// Fraction of the way (0..1) and its time derivative (1/s) at time `t`.
    fn progress(&self, t: f64) -> (f64, f64) {
        if self.total <= 0.0 || t >= self.total {
            return (1.0, 0.0);
        }
        if t <= 0.0 {
            return (0.0, 0.0);
        }
        // Normalised trapezoid: peak rate r so that the area is one.
        let r = 1.0 / (self.t_acc + self.t_flat);
        let a = if self.t_acc > 0.0 {
            r / self.t_acc
        } else {
            0.0
        };
        if t < self.t_acc {
            (0.5 * a * t * t, a * t)
        } else if t < self.t_acc + self.t_flat {
            (0.5 * a * self.t_acc * self.t_acc + r * (t - self.t_acc), r)
        } else {
            let rem = self.total - t;
            (1.0 - 0.5 * a * rem * rem, a * rem)
        }
    }

    /// Joint positions (deg) and speeds (deg/s) at time `t` after the start.
    pub fn at(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let (s, ds) = self.progress(t);
        let q = self
            .from
            .iter()
            .zip(&self.to)
            .map(|(a, b)| a + s * (b - a))
            .collect();
        let qd = self
            .from
            .iter()
            .zip(&self.to)
            .map(|(a, b)| ds * (b - a))
            .collect();
        (q, qd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: [JointLimits; 1] = [JointLimits {
        speed: 100.0,
        accel: 400.0,
    }];

    #[test]
    fn reaches_the_target_together_within_the_limits() {
        let from = [0.0, 10.0, -20.0];
        let to = [90.0, 0.0, 10.0];
        let m = Move::plan(&from, &to, &LIM);
        // 90 deg at 100 deg/s with 0.25 s ramps: 0.9 + 0.25 s.
        assert!((m.duration() - 1.15).abs() < 1e-12, "{}", m.duration());
        let (q0, v0) = m.at(0.0);
        assert_eq!((q0, v0), (from.to_vec(), vec![0.0; 3]));
        let (q1, v1) = m.at(m.duration());
        assert_eq!((q1, v1), (to.to_vec(), vec![0.0; 3]));
        let mut prev = m.at(0.0).0;
        for i in 1..=1000 {
            let t = m.duration() * i as f64 / 1000.0;
            let (q, v) = m.at(t);
            assert!(
                v.iter().all(|s| s.abs() <= 100.0 + 1e-9),
                "speed limit at {t}: {v:?}"
            );
            // Every joint moves monotonically toward its target.
            for k in 0..3 {
                assert!((q[k] - prev[k]) * (to[k] - from[k]) >= -1e-12);
            }
            prev = q;
        }
    }

    #[test]
    fn short_moves_are_triangular_and_zero_moves_take_no_time() {
        let m = Move::plan(&[0.0], &[4.0], &LIM);
        // 4 deg at 400 deg/s^2: 0.1 s up, 0.1 s down, peak 40 deg/s.
        assert!((m.duration() - 0.2).abs() < 1e-12);
        assert!((m.at(0.1).1[0] - 40.0).abs() < 1e-9);
        assert_eq!(Move::plan(&[1.0, 2.0], &[1.0, 2.0], &LIM).duration(), 0.0);
    }
}

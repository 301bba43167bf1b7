//! Standstill detection on a stream of joint samples: the robot has settled when every
//! joint's speed, estimated between consecutive samples, has stayed under a threshold for a
//! whole window of stream time, with no gap in the stream inside the window.

/// Settings of the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettleOptions {
    /// Largest joint speed that counts as standing still, deg/s.
    pub max_speed_deg_s: f64,
    /// How long the robot must stand still, s.
    pub window_s: f64,
    /// A longer interval between samples is a gap that restarts the window, s.
    pub max_gap_s: f64,
}

impl Default for SettleOptions {
    fn default() -> Self {
        SettleOptions {
            max_speed_deg_s: 0.01,
            window_s: 0.2,
            max_gap_s: 0.05,
        }
    }
}

/// Follows joint samples (time in s, joints in deg).
#[derive(Debug, Clone)]
pub struct SettleDetector {
    opts: SettleOptions,
    last: Option<(f64, Vec<f64>)>,
    still_since: Option<f64>,
}

impl SettleDetector {
    pub fn new(opts: SettleOptions) -> Self {
        SettleDetector {
            opts,
            last: None,
            still_since: None,
        }
    }

    /// Adds a sample; returns whether the robot is settled at this sample.
    pub fn push(&mut self, t: f64, joints: &[f64]) -> bool {
        if let Some((t0, q0)) = &self.last {
            let dt = t - t0;
            let moving = if dt <= 0.0 || dt > self.opts.max_gap_s || q0.len() != joints.len() {
                true
            } else {
                q0.iter()
                    .zip(joints)
                    .any(|(a, b)| ((b - a) / dt).abs() > self.opts.max_speed_deg_s)
            };
            if moving {
                self.still_since = None;
            } else if self.still_since.is_none() {
                self.still_since = Some(*t0);
            }
        }
        self.last = Some((t, joints.to_vec()));
        self.settled_at(t)
    }

    fn settled_at(&self, t: f64) -> bool {
        self.still_since
            .is_some_and(|s| t - s >= self.opts.window_s)
    }

    /// Forgets everything (a new move started).
    pub fn reset(&mut self) {
        self.last = None;
        self.still_since = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::motion::{JointLimits, Move};

    #[test]
    fn settles_only_after_a_still_window_at_the_end_of_a_move() {
        let m = Move::plan(
            &[0.0, 0.0],
            &[30.0, -10.0],
            &[JointLimits {
                speed: 50.0,
                accel: 200.0,
            }],
        );
        let mut d = SettleDetector::new(SettleOptions::default());
        let mut first_settled = None;
        for i in 0..1000 {
            let t = i as f64 * 0.004;
            let (q, _) = m.at(t);
            if d.push(t, &q) && first_settled.is_none() {
                first_settled = Some(t);
            }
        }
        let t = first_settled.expect("settles");
        assert!(
            t >= m.duration() + 0.2 - 0.01 && t <= m.duration() + 0.2 + 0.01,
            "settled at {t}, move {}",
            m.duration()
        );
    }

    #[test]
    fn a_gap_or_a_twitch_restarts_the_window() {
        let mut d = SettleDetector::new(SettleOptions::default());
        let q = [1.0, 2.0];
        for i in 0..60 {
            d.push(i as f64 * 0.004, &q);
        }
        assert!(d.push(0.240, &q));
        // A gap in the stream: not settled again until a full window has passed.
        assert!(!d.push(0.400, &q));
        assert!(!d.push(0.404, &q));
        // A twitch of 0.01 deg in 4 ms (2.5 deg/s).
        assert!(!d.push(0.408, &[1.01, 2.0]));
        let mut t = 0.408;
        let mut settled = false;
        while t < 0.7 {
            t += 0.004;
            settled = d.push(t, &[1.01, 2.0]);
        }
        assert!(settled);
    }
}

//! The offset and drift between the controller's clock (EgmClock) and the host's wall
//! clock, from the lower envelope of (host receipt − controller time): the smallest
//! difference in each one-second bucket is the one least delayed by the network and the
//! scheduler, and a straight line through those minima gives offset and drift.

use serde::Serialize;

/// Buckets kept for the fit (the last few minutes).
const BUCKETS: usize = 300;

/// The current estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClockEstimate {
    /// host − controller at the latest sample, ms (includes the transport delay).
    pub offset_ms: f64,
    /// Rate of change of the offset, parts per million.
    pub drift_ppm: f64,
    pub samples: u64,
    pub buckets: usize,
}

/// Follows (host, controller) time pairs.
#[derive(Debug, Clone, Default)]
pub struct ClockSync {
    /// (bucket start host time s, min difference s).
    minima: Vec<(f64, f64)>,
    samples: u64,
    latest_host: f64,
}

impl ClockSync {
    /// One message: host receipt and controller time, both seconds since the Unix epoch.
    pub fn push(&mut self, host_s: f64, robot_s: f64) {
        if !(host_s.is_finite() && robot_s.is_finite()) {
            return;
        }
        self.samples += 1;
        self.latest_host = host_s;
        let d = host_s - robot_s;
        let bucket = host_s.floor();
        match self.minima.last_mut() {
            Some((b, m)) if *b == bucket => *m = m.min(d),
            _ => {
                self.minima.push((bucket, d));
                if self.minima.len() > BUCKETS {
                    self.minima.remove(0);
                }
            }
        }
    }

    pub fn estimate(&self) -> Option<ClockEstimate> {
        let n = self.minima.len();
        let (_, last) = *self.minima.last()?;
        if n < 3 {
            return Some(ClockEstimate {
                offset_ms: last * 1e3,
                drift_ppm: 0.0,
                samples: self.samples,
                buckets: n,
            });
        }
        let t0 = self.minima[0].0;
        let (sx, sy) = self
            .minima
            .iter()
            .fold((0.0, 0.0), |(a, b), (t, d)| (a + t - t0, b + d));
        let (mx, my) = (sx / n as f64, sy / n as f64);
        let (sxy, sxx) = self.minima.iter().fold((0.0, 0.0), |(a, b), (t, d)| {
            let x = t - t0 - mx;
            (a + x * (d - my), b + x * x)
        });
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let offset = my + slope * (self.latest_host - t0 - mx);
        Some(ClockEstimate {
            offset_ms: offset * 1e3,
            drift_ppm: slope * 1e6,
            samples: self.samples,
            buckets: n,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_offset_and_drift_under_one_sided_delay() {
        let mut c = ClockSync::default();
        let mut rng = cablecal_model::rng::Rng::new(3);
        // Controller clock 25 ms behind and running 40 ppm slow; delays 0.2 to 5 ms.
        for i in 0..(250 * 60) {
            let host = 1.7e9 + i as f64 * 0.004;
            let robot = host - 0.025 - (host - 1.7e9) * 40e-6;
            let delay = 0.0002 + 0.0048 * rng.uniform().powi(4);
            c.push(host + delay, robot);
        }
        let e = c.estimate().unwrap();
        let truth = 25.0 + 60.0 * 40e-3;
        assert!((e.offset_ms - truth).abs() < 0.3, "{e:?}");
        assert!((e.drift_ppm - 40.0).abs() < 5.0, "{e:?}");
    }
}

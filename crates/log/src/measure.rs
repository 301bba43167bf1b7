//! The measurement of one point, as a pure state machine over timestamped stream events:
//! after RAPID reports the move done, wait until the EGM joints have stood still for the
//! settle window, then average joints and cable length over the measurement window. A
//! window with motion, a gap in either stream, an indicator fault, too few samples or too
//! much spread is disturbed and is measured again; it never becomes a point.
//!
//! The live daemon and `calibrate --rederive` feed the same machine, so a point re-derived
//! from the raw streams comes out of exactly the same logic.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One EGM feedback message as the window logic sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct EgmSample {
    /// Host monotonic time of receipt, ns.
    pub mono_ns: u64,
    pub seq: u32,
    /// True when sequence numbers were lost (or reset) right before this message.
    pub gap_before: bool,
    pub joints_deg: Vec<f64>,
    /// Controller time, s (EgmClock), when present.
    pub robot_time_s: Option<f64>,
}

/// One indicator reading: sample time (host monotonic, ns) and value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthSample {
    pub mono_ns: u64,
    pub value: f64,
}

/// Thresholds of the window logic (from `[acquire]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WindowOptions {
    /// The robot stands still when no joint moves more than this, degrees.
    pub settle_spread_deg: f64,
    /// How long it must stand still before a window opens, nanoseconds.
    pub settle_window_ns: u64,
    /// Length of the averaging window, nanoseconds.
    pub window_ns: u64,
    /// Largest standard deviation of the cable length in a good window, mm.
    pub max_length_std_mm: f64,
    /// Longest pause of either stream inside a good window, nanoseconds.
    pub max_stream_gap_ns: u64,
    /// Fewest EGM messages in a good window.
    pub min_egm_samples: usize,
    /// Fewest indicator readings in a good window.
    pub min_readings: usize,
    /// Joints every EGM sample must carry (the robot file's); 0 accepts any (logs written
    /// before the check).
    #[serde(default)]
    pub joints: usize,
    /// Largest difference of any mean joint from the commanded target, degrees; 0 does not
    /// check (logs written before the check).
    #[serde(default)]
    pub target_tolerance_deg: f64,
}

impl Default for WindowOptions {
    /// The daemon's `[acquire]` defaults (a real cell: half a second of standstill, then a
    /// one-second window), also what a ROS 2 bag without its own settings is read with.
    fn default() -> Self {
        WindowOptions {
            settle_spread_deg: 0.01,
            settle_window_ns: 500_000_000,
            window_ns: 1_000_000_000,
            max_length_std_mm: 0.05,
            max_stream_gap_ns: 200_000_000,
            min_egm_samples: 50,
            min_readings: 10,
            joints: 0,
            target_tolerance_deg: 0.2,
        }
    }
}

/// Why a window was not stored.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Disturbance {
    /// A joint moved during the window.
    Motion {
        /// The joint (0-based).
        joint: usize,
        /// Its spread over the window, degrees.
        spread_deg: f64,
    },
    /// EGM messages were lost inside the window.
    EgmGap {
        /// Sequence number after the gap.
        seq: u32,
    },
    /// A stream paused longer than allowed.
    StreamGap {
        /// `egm` or `indicator`.
        stream: &'static str,
        /// The pause, milliseconds.
        gap_ms: f64,
    },
    /// The indicator failed a poll inside the window.
    IndicatorFault {
        /// The fault kind.
        fault: String,
    },
    /// The cable length spread more than allowed.
    LengthSpread {
        /// Its standard deviation over the window, mm.
        std_mm: f64,
    },
    /// Too few samples in the window.
    TooFewSamples {
        /// EGM messages in it.
        egm: usize,
        /// Indicator readings in it.
        readings: usize,
    },
    /// An EGM sample with another number of joints than the robot has.
    WrongJointCount {
        /// The robot's joints.
        expected: usize,
        /// The sample's.
        found: usize,
    },
    /// The robot stands still, but not at the commanded target.
    OffTarget {
        /// The joint (0-based) farthest off.
        joint: usize,
        /// How far, degrees.
        deviation_deg: f64,
    },
}

/// A stored measurement: means, spreads, counts and the window's times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Measured {
    /// Mean joint angles over the window, degrees.
    pub joints_deg: Vec<f64>,
    /// Their standard deviations, degrees.
    pub joints_std_deg: Vec<f64>,
    /// Mean cable length, in the indicator's unit (mm).
    pub length: f64,
    /// Its standard deviation, same unit.
    pub length_std: f64,
    /// EGM messages averaged.
    pub egm_samples: usize,
    /// Indicator readings averaged.
    pub readings: usize,
    /// Start of the window, host monotonic clock, nanoseconds.
    pub start_mono_ns: u64,
    /// End of the window, nanoseconds (monotonic).
    pub end_mono_ns: u64,
    /// EGM sequence number of the window's first message.
    pub first_seq: u32,
    /// And of its last.
    pub last_seq: u32,
    /// Controller time range of the window's EGM messages, s.
    pub robot_time_s: Option<[f64; 2]>,
}

/// What a finished window gave.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Point(Measured),
    Disturbed(Disturbance),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Idle,
    Settling,
    Collecting { start: u64, end: u64 },
}

/// The machine for one pose at a time.
#[derive(Debug, Clone)]
pub struct Measurer {
    opts: WindowOptions,
    phase: Phase,
    egm: Vec<EgmSample>,
    lengths: Vec<LengthSample>,
    /// Indicator faults as (request start, failure) host monotonic times.
    faults: Vec<(u64, u64, String)>,
    /// Latest time the indicator stream has reported up to (reading or fault).
    indicator_until: u64,
    /// The commanded target, degrees.
    target: Option<Vec<f64>>,
    /// Start and end (host monotonic, ns) of the last window finished, stored or not.
    last_window: Option<(u64, u64)>,
}

/// Mean and (population) standard deviation.
fn mean_std(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let (n, sum) = values
        .clone()
        .fold((0usize, 0.0), |(n, s), v| (n + 1, s + v));
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = sum / n as f64;
    let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
    (mean, var.sqrt())
}

impl Measurer {
    pub fn new(opts: WindowOptions) -> Self {
        Measurer {
            opts,
            phase: Phase::Idle,
            egm: Vec::new(),
            lengths: Vec::new(),
            faults: Vec::new(),
            indicator_until: 0,
            target: None,
            last_window: None,
        }
    }

    /// The commanded target (degrees) the next windows must match, within the options'
    /// tolerance.
    pub fn set_target(&mut self, target: &[f64]) {
        self.target = Some(target.to_vec());
    }

    pub fn options(&self) -> &WindowOptions {
        &self.opts
    }

    /// Start and end (host monotonic, ns) of the last window [`Measurer::poll`] finished,
    /// whether it became a point or was disturbed: what the robot time spent on it is
    /// counted from.
    pub fn last_window(&self) -> Option<(u64, u64)> {
        self.last_window
    }

    /// True while a pose is being measured.
    pub fn busy(&self) -> bool {
        self.phase != Phase::Idle
    }

    /// RAPID reported the move done at `at_ns`: measure once the EGM joints have stood
    /// still for the settle window (which may reach back before `at_ns`). The measurement
    /// window itself never starts before `at_ns`.
    pub fn begin(&mut self, at_ns: u64) {
        self.lengths.retain(|s| s.mono_ns >= at_ns);
        self.faults.retain(|f| f.1 >= at_ns);
        self.phase = Phase::Settling;
    }

    /// Stops measuring (the pose was given up).
    pub fn cancel(&mut self) {
        self.phase = Phase::Idle;
    }

    pub fn push_egm(&mut self, s: EgmSample) {
        if s.gap_before && !self.collecting() {
            // A gap restarts standstill: nothing before it counts.
            self.egm.clear();
        }
        let t = s.mono_ns;
        self.egm.push(s);
        if self.phase == Phase::Settling && self.settled_at(t) {
            self.phase = Phase::Collecting {
                start: t,
                end: t + self.opts.window_ns,
            };
            self.egm.retain(|e| e.mono_ns >= t);
            self.lengths.retain(|l| l.mono_ns >= t);
            self.faults.retain(|f| f.1 >= t);
        }
        if !self.collecting() {
            // Keep only what the settle test can still need.
            let keep = t.saturating_sub(self.opts.settle_window_ns + self.opts.max_stream_gap_ns);
            if self.egm.first().is_some_and(|e| e.mono_ns < keep) {
                self.egm.retain(|e| e.mono_ns >= keep);
            }
        }
    }

    pub fn push_length(&mut self, s: LengthSample) {
        self.indicator_until = self.indicator_until.max(s.mono_ns);
        if self.phase != Phase::Idle {
            self.lengths.push(s);
            if self.phase == Phase::Settling && self.lengths.len() > 4096 {
                self.lengths.drain(..2048);
            }
        }
    }

    /// An indicator poll that failed: its request went out at `from_ns`, the failure was
    /// known at `to_ns`.
    pub fn push_fault(&mut self, from_ns: u64, to_ns: u64, fault: String) {
        self.indicator_until = self.indicator_until.max(to_ns);
        if self.phase != Phase::Idle {
            self.faults.push((from_ns, to_ns, fault));
            if self.phase == Phase::Settling && self.faults.len() > 1024 {
                self.faults.drain(..512);
            }
        }
    }

    fn collecting(&self) -> bool {
        matches!(self.phase, Phase::Collecting { .. })
    }

    /// Standstill: the EGM samples cover the whole settle window ending at `t` without a
    /// gap, and no joint spreads more than the threshold over it.
    fn settled_at(&self, t: u64) -> bool {
        // The window must be covered: a sample at or before its start.
        if self.egm.is_empty() || self.egm[0].mono_ns + self.opts.settle_window_ns > t {
            return false;
        }
        let from = t - self.opts.settle_window_ns;
        let Some(first) = self.egm.iter().position(|e| e.mono_ns >= from) else {
            return false;
        };
        let window = &self.egm[first.saturating_sub(1)..];
        if window
            .windows(2)
            .any(|w| w[1].gap_before || w[1].mono_ns - w[0].mono_ns > self.opts.max_stream_gap_ns)
        {
            return false;
        }
        let joints = window[0].joints_deg.len();
        (0..joints).all(|j| {
            let (lo, hi) = window.iter().fold((f64::MAX, f64::MIN), |(lo, hi), e| {
                let v = e.joints_deg.get(j).copied().unwrap_or(f64::NAN);
                (lo.min(v), hi.max(v))
            });
            hi - lo <= self.opts.settle_spread_deg
        })
    }

    /// Finishes the window once both streams have reported past its end, or once `now_ns`
    /// is a stream gap past it. Only the first can give a point: the indicator polls one
    /// request at a time, so once it has reported (a reading or a fault) past the end, every
    /// poll that went out inside the window has been told, and a failed one disturbs it. A
    /// window still waiting on a stream a gap after its end is disturbed by that stream's
    /// silence (however late the loop that calls this runs, a fault reported afterwards can
    /// never overlap a point). A disturbed window starts the settle wait again.
    pub fn poll(&mut self, now_ns: u64) -> Option<Outcome> {
        let Phase::Collecting { start, end } = self.phase else {
            return None;
        };
        let egm_until = self.egm.last().map_or(start, |e| e.mono_ns);
        let egm_past = egm_until >= end;
        let indicator_past = self.indicator_until >= end;
        let overdue = now_ns >= end + self.opts.max_stream_gap_ns;
        if !(overdue || egm_past && indicator_past) {
            return None;
        }
        let outcome = match (egm_past, indicator_past) {
            (true, true) => self.evaluate(start, end),
            (false, _) => silent("egm", now_ns, egm_until),
            (true, false) => silent("indicator", now_ns, self.indicator_until.max(start)),
        };
        self.last_window = Some((start, end));
        match outcome {
            Outcome::Point(_) => self.phase = Phase::Idle,
            Outcome::Disturbed(_) => {
                self.phase = Phase::Settling;
                self.egm.retain(|e| e.mono_ns >= end);
                self.lengths.retain(|l| l.mono_ns >= end);
                self.faults.retain(|f| f.1 >= end);
            }
        }
        Some(outcome)
    }

    fn evaluate(&self, start: u64, end: u64) -> Outcome {
        let o = &self.opts;
        let egm: Vec<&EgmSample> = self
            .egm
            .iter()
            .filter(|e| e.mono_ns >= start && e.mono_ns <= end)
            .collect();
        let lengths: Vec<&LengthSample> = self
            .lengths
            .iter()
            .filter(|l| l.mono_ns >= start && l.mono_ns <= end)
            .collect();
        if let Some(d) = self.stream_disturbance(&egm, &lengths, start, end) {
            return Outcome::Disturbed(d);
        }
        let (mean, std) = match joint_means(&egm, o.settle_spread_deg) {
            Ok(m) => m,
            Err(d) => return Outcome::Disturbed(d),
        };
        if let Some(d) = self.off_target(&mean) {
            return Outcome::Disturbed(d);
        }
        let (length, length_std) = mean_std(lengths.iter().map(|l| l.value));
        if length_std.is_nan() || length_std > o.max_length_std_mm {
            return Outcome::Disturbed(Disturbance::LengthSpread { std_mm: length_std });
        }
        let times: Vec<f64> = egm.iter().filter_map(|e| e.robot_time_s).collect();
        Outcome::Point(Measured {
            joints_deg: mean,
            joints_std_deg: std,
            length,
            length_std,
            egm_samples: egm.len(),
            readings: lengths.len(),
            start_mono_ns: start,
            end_mono_ns: end,
            first_seq: egm[0].seq,
            last_seq: egm[egm.len() - 1].seq,
            robot_time_s: (times.len() == egm.len()).then(|| [times[0], times[times.len() - 1]]),
        })
    }

    /// The joint farthest from the commanded target, if beyond the tolerance.
    fn off_target(&self, mean: &[f64]) -> Option<Disturbance> {
        let tolerance = self.opts.target_tolerance_deg;
        let target = self.target.as_ref().filter(|_| tolerance > 0.0)?;
        let (joint, deviation_deg) = mean
            .iter()
            .zip(target)
            .map(|(m, t)| (m - t).abs())
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        (deviation_deg > tolerance).then_some(Disturbance::OffTarget {
            joint: joint + 1,
            deviation_deg,
        })
    }

    /// What disturbed the streams in the window `start..=end`, if anything: an indicator
    /// fault, lost EGM messages, a gap in either stream, too few samples.
    fn stream_disturbance(
        &self,
        egm: &[&EgmSample],
        lengths: &[&LengthSample],
        start: u64,
        end: u64,
    ) -> Option<Disturbance> {
        let o = &self.opts;
        if let Some(f) = self.faults.iter().find(|f| f.0 <= end && f.1 >= start) {
            return Some(Disturbance::IndicatorFault { fault: f.2.clone() });
        }
        if let Some(e) = egm.iter().skip(1).find(|e| e.gap_before) {
            return Some(Disturbance::EgmGap { seq: e.seq });
        }
        let egm_times: Vec<u64> = egm.iter().map(|e| e.mono_ns).collect();
        let len_times: Vec<u64> = lengths.iter().map(|l| l.mono_ns).collect();
        for (stream, times) in [("egm", &egm_times), ("indicator", &len_times)] {
            let g = largest_gap(times, start, end);
            if g > o.max_stream_gap_ns {
                return Some(Disturbance::StreamGap {
                    stream,
                    gap_ms: g as f64 / 1e6,
                });
            }
        }
        if let Some(e) = egm
            .iter()
            .find(|e| o.joints > 0 && e.joints_deg.len() != o.joints)
        {
            return Some(Disturbance::WrongJointCount {
                expected: o.joints,
                found: e.joints_deg.len(),
            });
        }
        if egm.len() < o.min_egm_samples || lengths.len() < o.min_readings {
            return Some(Disturbance::TooFewSamples {
                egm: egm.len(),
                readings: lengths.len(),
            });
        }
        None
    }
}

/// A window given up on `stream`, silent since `since` at `now` (both ns).
fn silent(stream: &'static str, now: u64, since: u64) -> Outcome {
    Outcome::Disturbed(Disturbance::StreamGap {
        stream,
        gap_ms: now.saturating_sub(since) as f64 / 1e6,
    })
}

/// The longest stretch without a sample in `start..=end`, counting both ends, ns.
fn largest_gap(times: &[u64], start: u64, end: u64) -> u64 {
    let mut t: Vec<u64> = Vec::with_capacity(times.len() + 2);
    t.push(start);
    t.extend_from_slice(times);
    t.push(end);
    t.windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .max()
        .unwrap_or(0)
}

/// Mean and standard deviation of every joint over the window's EGM samples, or the motion
/// that disturbed it (a joint whose range exceeds `settle_spread_deg`).
fn joint_means(
    egm: &[&EgmSample],
    settle_spread_deg: f64,
) -> Result<(Vec<f64>, Vec<f64>), Disturbance> {
    let joints = egm[0].joints_deg.len();
    let mut mean = Vec::with_capacity(joints);
    let mut std = Vec::with_capacity(joints);
    for j in 0..joints {
        let values = egm
            .iter()
            .map(|e| e.joints_deg.get(j).copied().unwrap_or(f64::NAN));
        let (lo, hi) = values
            .clone()
            .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
        // NaN (a short joint vector) counts as motion.
        if (hi - lo).is_nan() || hi - lo > settle_spread_deg {
            return Err(Disturbance::Motion {
                joint: j + 1,
                spread_deg: hi - lo,
            });
        }
        let (m, s) = mean_std(values);
        mean.push(m);
        std.push(s);
    }
    Ok((mean, std))
}

#[cfg(test)]
#[path = "measure_tests.rs"]
mod tests;

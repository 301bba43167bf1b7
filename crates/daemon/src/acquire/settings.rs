//! The measurement run's own tables of the configuration file: `[acquire]` (output, the
//! settle and window logic, the cell geometry guess) and `[plan]` (how poses are generated).
//! Every key has a default; values are checked by `validate`, whose errors name the key.

use crate::error::{KeyError, within};
use cablecal_log::measure::WindowOptions;
use serde::{Deserialize, Serialize};

/// `[acquire]`: the output file and the measurement of one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AcquireTable {
    /// Directory for logs named by time (default: $STATE_DIRECTORY, else ./recordings).
    pub output_dir: Option<String>,
    /// Session id (default: generated from the start time). A session is one sensor tare.
    pub session: Option<String>,
    /// Start a new file after this many MiB (0 = never).
    pub split_size_mb: f64,
    /// Start a new file after this many seconds (0 = never).
    pub split_duration_s: f64,
    /// Chunk compression: zstd | lz4 | none.
    pub compression: String,
    /// Finish the current chunk and sync the file at least this often (checked every 50 ms):
    /// the default 500 ms keeps what a crash can lose under one second.
    pub flush_interval_ms: u64,
    /// Robot model file (TOML); default: the built-in IRB 120 nominal model.
    pub robot_file: Option<String>,
    /// Cable attachment point in the flange frame, mm (a guess; identified later).
    pub tool_mm: [f64; 3],
    /// Cable anchor in the robot base frame, mm (a guess; identified later).
    pub anchor_mm: [f64; 3],
    /// The robot stands still when no joint moves more than this within the settle window.
    pub settle_spread_deg: f64,
    /// How long the robot must stand still before the measurement window opens.
    pub settle_window_ms: f64,
    /// The measurement window over which joints and cable length are averaged.
    pub window_ms: f64,
    /// A window whose cable-length standard deviation is above this is disturbed.
    pub max_length_std_mm: f64,
    /// A window with a longer pause in either stream (EGM or indicator) is disturbed.
    pub max_stream_gap_ms: f64,
    /// Fewest EGM messages and indicator readings a good window holds.
    pub min_egm_samples: usize,
    pub min_readings: usize,
    /// A window whose mean joints differ from the commanded target by more than this (any
    /// joint) is not the pose that was commanded: it is refused and the pose commanded again.
    pub target_tolerance_deg: f64,
    /// A pose not reached (RAPID's done) within this time is commanded again.
    pub move_timeout_s: f64,
    /// A pose not measured within this time is given up (logged and counted).
    pub pose_timeout_s: f64,
    /// Shortest interval between RWS requests (the controller allows about 20 per second).
    pub rws_min_interval_ms: f64,
    /// Rate of the Foxglove channels that follow the robot (`/joint_states`, `/tf`, the
    /// cable in `/scene`), Hz; the EGM stream itself is always logged in full. 0 = off.
    pub foxglove_hz: f64,
}

impl Default for AcquireTable {
    fn default() -> Self {
        // The window logic's defaults are the log format's own (one definition of a point).
        let w = WindowOptions::default();
        let ms = |ns: u64| ns as f64 / 1e6;
        AcquireTable {
            output_dir: None,
            session: None,
            split_size_mb: 0.0,
            split_duration_s: 0.0,
            compression: "zstd".into(),
            flush_interval_ms: 500,
            robot_file: None,
            tool_mm: [0.0, 0.0, 0.0],
            anchor_mm: [400.0, -400.0, 0.0],
            settle_spread_deg: w.settle_spread_deg,
            settle_window_ms: ms(w.settle_window_ns),
            window_ms: ms(w.window_ns),
            max_length_std_mm: w.max_length_std_mm,
            max_stream_gap_ms: ms(w.max_stream_gap_ns),
            min_egm_samples: w.min_egm_samples,
            min_readings: w.min_readings,
            target_tolerance_deg: w.target_tolerance_deg,
            move_timeout_s: 60.0,
            pose_timeout_s: 180.0,
            rws_min_interval_ms: 55.0,
            foxglove_hz: 10.0,
        }
    }
}

/// Most points one run may plan (`--points`, `[plan] points`): days of a cell at a point
/// a second.
pub const MAX_PLAN_POINTS: usize = 100_000;

/// `[plan]`: generated calibration poses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanTable {
    /// Poses a run measures when `--points` is not given (what the systemd unit runs).
    pub points: Option<usize>,
    pub seed: u64,
    /// Fraction of each joint's range (centred) that poses are drawn from.
    pub range_fraction: f64,
    /// Joints 4 and 6 are kept within this many degrees of zero (cable wrap).
    pub wrist_limit_deg: f64,
    /// Distance from the anchor to the cable point the sensor can measure, mm.
    pub cable_range_mm: [f64; 2],
    /// Box the cable point must stay in (robot base frame, mm).
    pub workspace_min_mm: [f64; 3],
    pub workspace_max_mm: [f64; 3],
    /// How poses are chosen: `i-optimal` (for the least predicted position error over the
    /// workspace, every prefix a good design) or `spread` (farthest apart in joint space).
    pub design: String,
    /// Feasible random poses an `i-optimal` plan chooses from (at least ten per point).
    pub candidates: usize,
    /// Plan for the gravity compliance the calibration's model selection may add.
    pub compliance: bool,
    /// The expected standard deviation of one point's cable length after the fit, mm: it
    /// scales the plan's predicted position sigma.
    pub noise_mm: f64,
    /// Joint speeds of the moves, deg/s (one entry: every joint; empty: the robot file's
    /// `max_speed_deg_s`, else 100).
    pub joint_speed_deg_s: Vec<f64>,
    /// Joint accelerations of the moves, deg/s² (one entry: every joint).
    pub joint_accel_deg_s2: Vec<f64>,
    /// Robot time per pose besides the move and the `[acquire]` settle and measurement
    /// windows: the controller's standstill wait and the command's round trips, s.
    pub pose_overhead_s: f64,
    /// Stop once the online calibration predicts this position sigma, mm (`--points` or
    /// `points` is then the most a run measures); none: measure every pose.
    pub until_sigma_mm: Option<f64>,
    /// Stop once a run has cost this much robot time, minutes; none: no bound.
    pub max_cell_minutes: Option<f64>,
}

/// `[plan] design` names.
pub const DESIGNS: [&str; 2] = ["i-optimal", "spread"];

impl Default for PlanTable {
    fn default() -> Self {
        PlanTable {
            points: None,
            seed: 1,
            range_fraction: 0.8,
            wrist_limit_deg: 180.0,
            cable_range_mm: [50.0, 1200.0],
            workspace_min_mm: [-700.0, -700.0, 50.0],
            workspace_max_mm: [700.0, 700.0, 900.0],
            design: "i-optimal".into(),
            candidates: 20_000,
            compliance: true,
            noise_mm: 0.005,
            joint_speed_deg_s: Vec::new(),
            joint_accel_deg_s2: vec![500.0],
            pose_overhead_s: 0.5,
            until_sigma_mm: None,
            max_cell_minutes: None,
        }
    }
}

/// Most samples a window may require: a window of a minute at 1 kHz.
const MAX_SAMPLES: f64 = 60_000.0;

impl AcquireTable {
    /// The thresholds of the measurement window, in its units (ns); the joint count is
    /// the robot's, set by the caller.
    pub fn window_options(&self) -> WindowOptions {
        let ns = |ms: f64| (ms * 1e6).round() as u64;
        WindowOptions {
            settle_spread_deg: self.settle_spread_deg,
            settle_window_ns: ns(self.settle_window_ms),
            window_ns: ns(self.window_ms),
            max_length_std_mm: self.max_length_std_mm,
            max_stream_gap_ns: ns(self.max_stream_gap_ms),
            min_egm_samples: self.min_egm_samples,
            min_readings: self.min_readings,
            joints: 0,
            target_tolerance_deg: self.target_tolerance_deg,
        }
    }

    /// Every duration, threshold and rate of the table with its bounds (lowest, highest):
    /// values beyond them are mistakes (a timeout of 10^20 s, a window of 10^300 ms), not
    /// settings.
    fn bounded(&self) -> [(&'static str, f64, f64, f64); 9] {
        [
            ("settle_spread_deg", self.settle_spread_deg, 1e-6, 10.0),
            (
                "target_tolerance_deg",
                self.target_tolerance_deg,
                1e-4,
                10.0,
            ),
            ("settle_window_ms", self.settle_window_ms, 1.0, 60_000.0),
            ("window_ms", self.window_ms, 10.0, 600_000.0),
            ("max_length_std_mm", self.max_length_std_mm, 1e-6, 100.0),
            ("max_stream_gap_ms", self.max_stream_gap_ms, 1.0, 60_000.0),
            ("move_timeout_s", self.move_timeout_s, 0.1, 3600.0),
            ("pose_timeout_s", self.pose_timeout_s, 0.1, 86_400.0),
            (
                "rws_min_interval_ms",
                self.rws_min_interval_ms,
                0.0,
                10_000.0,
            ),
        ]
    }

    pub fn validate(&self) -> Result<(), KeyError> {
        if !matches!(self.compression.as_str(), "zstd" | "lz4" | "none") {
            return Err(format!(
                "[acquire] compression: {:?} (zstd, lz4 or none)",
                self.compression
            )
            .into());
        }
        for (k, v, lo, hi) in self.bounded() {
            within(&format!("[acquire] {k}"), v, lo, hi)?;
        }
        for (k, v, lo, hi) in [
            ("split_size_mb", self.split_size_mb, 0.01, 1e6),
            ("split_duration_s", self.split_duration_s, 0.1, 1e6),
            ("foxglove_hz", self.foxglove_hz, 0.01, 250.0),
        ] {
            if v != 0.0 {
                within(&format!("[acquire] {k} (0 = never)"), v, lo, hi)?;
            }
        }
        if self.flush_interval_ms == 0 || self.flush_interval_ms > 1000 {
            return Err(format!(
                "[acquire] flush_interval_ms: {} (1 to 1000: a crash may lose at most one second)",
                self.flush_interval_ms
            )
            .into());
        }
        for (k, v) in [
            ("min_egm_samples", self.min_egm_samples),
            ("min_readings", self.min_readings),
        ] {
            within(&format!("[acquire] {k}"), v as f64, 2.0, MAX_SAMPLES)?;
        }
        if let Some(s) = &self.session
            && (s.is_empty() || s.contains(['/', '\\', '\n']))
        {
            return Err(format!("[acquire] session: {s:?} is not a usable id").into());
        }
        if self
            .tool_mm
            .iter()
            .chain(&self.anchor_mm)
            .any(|v| !v.is_finite())
        {
            return Err("[acquire] tool_mm and anchor_mm must be finite".into());
        }
        Ok(())
    }
}

impl PlanTable {
    /// The design keys: a known design, enough candidates, sane noise, speeds and times.
    fn validate_design(&self) -> Result<(), KeyError> {
        if !DESIGNS.contains(&self.design.as_str()) {
            return Err(format!(
                "[plan] design: {:?} (one of {})",
                self.design,
                DESIGNS.join(", ")
            )
            .into());
        }
        within("[plan] candidates", self.candidates as f64, 100.0, 1e6)?;
        within("[plan] noise_mm", self.noise_mm, 1e-6, 10.0)?;
        within("[plan] pose_overhead_s", self.pose_overhead_s, 0.0, 600.0)?;
        for v in &self.joint_speed_deg_s {
            within("[plan] joint_speed_deg_s", *v, 0.1, 10_000.0)?;
        }
        if self.joint_accel_deg_s2.is_empty() {
            return Err(
                "[plan] joint_accel_deg_s2: empty (give one value, or one per joint)"
                    .to_string()
                    .into(),
            );
        }
        for v in &self.joint_accel_deg_s2 {
            within("[plan] joint_accel_deg_s2", *v, 0.1, 100_000.0)?;
        }
        if let Some(v) = self.until_sigma_mm {
            within("[plan] until_sigma_mm", v, 1e-6, 100.0)?;
        }
        if let Some(v) = self.max_cell_minutes {
            within("[plan] max_cell_minutes", v, 0.01, 1e6)?;
        }
        Ok(())
    }

    pub fn validate(&self) -> Result<(), KeyError> {
        if !(self.range_fraction > 0.0 && self.range_fraction <= 1.0) {
            return Err(format!(
                "[plan] range_fraction: {} (above 0, at most 1)",
                self.range_fraction
            )
            .into());
        }
        within("[plan] wrist_limit_deg", self.wrist_limit_deg, 1.0, 360.0)?;
        if let Some(n) = self.points
            && !(1..=MAX_PLAN_POINTS).contains(&n)
        {
            return Err(format!("[plan] points: {n} (1 to {MAX_PLAN_POINTS})").into());
        }
        self.validate_design()?;
        let [lo, hi] = self.cable_range_mm;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi) {
            return Err(format!("[plan] cable_range_mm: [{lo}, {hi}] is not a range").into());
        }
        for k in 0..3 {
            let (a, b) = (self.workspace_min_mm[k], self.workspace_max_mm[k]);
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(format!(
                    "[plan] workspace_min_mm / workspace_max_mm: axis {k} [{a}, {b}] is not a range"
                )
                .into());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_errors_name_the_key() {
        AcquireTable::default().validate().unwrap();
        PlanTable::default().validate().unwrap();
        let t = AcquireTable {
            window_ms: 0.0,
            ..Default::default()
        };
        assert!(t.validate().unwrap_err().to_string().contains("window_ms"));
        let t = AcquireTable {
            flush_interval_ms: 5000,
            ..Default::default()
        };
        assert!(
            t.validate()
                .unwrap_err()
                .to_string()
                .contains("flush_interval_ms")
        );
        let p = PlanTable {
            cable_range_mm: [900.0, 100.0],
            ..Default::default()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("cable_range_mm")
        );
    }
}

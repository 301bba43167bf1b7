//! The measurement run's own tables of the configuration file: `[acquire]` (output, the
//! settle and window logic, the cell geometry guess) and `[plan]` (how poses are generated).
//! Every key has a default; values are checked by `validate`, whose errors name the key.

use crate::error::KeyError;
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
}

impl Default for AcquireTable {
    fn default() -> Self {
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
            settle_spread_deg: 0.01,
            settle_window_ms: 500.0,
            window_ms: 1000.0,
            max_length_std_mm: 0.05,
            max_stream_gap_ms: 200.0,
            min_egm_samples: 50,
            min_readings: 10,
            target_tolerance_deg: 0.2,
            move_timeout_s: 60.0,
            pose_timeout_s: 180.0,
            rws_min_interval_ms: 55.0,
        }
    }
}

/// `[plan]`: generated calibration poses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanTable {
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
}

impl Default for PlanTable {
    fn default() -> Self {
        PlanTable {
            seed: 1,
            range_fraction: 0.8,
            wrist_limit_deg: 180.0,
            cable_range_mm: [50.0, 1200.0],
            workspace_min_mm: [-700.0, -700.0, 50.0],
            workspace_max_mm: [700.0, 700.0, 900.0],
        }
    }
}

fn positive(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{key}: {v} must be a positive number").into())
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(format!("{key}: {v} must be zero or positive").into())
    }
}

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

    pub fn validate(&self) -> Result<(), KeyError> {
        if !matches!(self.compression.as_str(), "zstd" | "lz4" | "none") {
            return Err(format!(
                "[acquire] compression: {:?} (zstd, lz4 or none)",
                self.compression
            )
            .into());
        }
        for (k, v) in [
            ("settle_spread_deg", self.settle_spread_deg),
            ("target_tolerance_deg", self.target_tolerance_deg),
            ("settle_window_ms", self.settle_window_ms),
            ("window_ms", self.window_ms),
            ("max_length_std_mm", self.max_length_std_mm),
            ("max_stream_gap_ms", self.max_stream_gap_ms),
            ("move_timeout_s", self.move_timeout_s),
            ("pose_timeout_s", self.pose_timeout_s),
        ] {
            positive(&format!("[acquire] {k}"), v)?;
        }
        for (k, v) in [
            ("split_size_mb", self.split_size_mb),
            ("split_duration_s", self.split_duration_s),
            ("rws_min_interval_ms", self.rws_min_interval_ms),
        ] {
            non_negative(&format!("[acquire] {k}"), v)?;
        }
        if self.flush_interval_ms == 0 || self.flush_interval_ms > 1000 {
            return Err(format!(
                "[acquire] flush_interval_ms: {} (1 to 1000: a crash may lose at most one second)",
                self.flush_interval_ms
            )
            .into());
        }
        if self.min_egm_samples < 2 || self.min_readings < 2 {
            return Err("[acquire] min_egm_samples and min_readings must be at least 2".into());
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
    pub fn validate(&self) -> Result<(), KeyError> {
        if !(self.range_fraction > 0.0 && self.range_fraction <= 1.0) {
            return Err(format!(
                "[plan] range_fraction: {} (above 0, at most 1)",
                self.range_fraction
            )
            .into());
        }
        positive("[plan] wrist_limit_deg", self.wrist_limit_deg)?;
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

//! `[sim]`: the simulated cell of `acquire --sim`. Every figure of the simulation is here;
//! the defaults are those of a good real cell, with the robot's motion sped up.

use crate::error::{KeyError, within};
use serde::{Deserialize, Serialize};

/// The `[sim]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimTable {
    /// The robot's true kinematics: "table4" (the paper's calibrated IRB 120), "nominal", or
    /// a robot file path.
    pub true_robot: String,
    /// True cable anchor (base frame) and attachment point (flange frame), mm.
    pub true_anchor_mm: [f64; 3],
    pub true_tool_mm: [f64; 3],
    /// True gravity compliance per joint, millidegrees per metre of lever arm (joints whose
    /// axis is not always horizontal ignore theirs); empty: the true robot file's values.
    pub true_compliance_mdeg_per_m: Vec<f64>,
    /// True first-harmonic joint errors per joint, [sine, cosine] amplitudes in degrees;
    /// empty: the true robot file's values.
    pub true_harmonic_deg: Vec<[f64; 2]>,
    /// The indicator reads the anchor-to-tool distance minus this, mm.
    pub cable_zero_mm: f64,
    /// Standard deviation of each indicator reading's noise, mm.
    pub cable_noise_mm: f64,
    /// Standard deviation of each reported joint angle's noise (encoder), degrees.
    pub joint_noise_deg: f64,
    /// The robot's motion and RAPID's settle time run this many times faster than real time.
    pub time_scale: f64,
    /// Joint speed and acceleration of MoveAbsJ (simulated time).
    pub joint_speed_deg_s: f64,
    pub joint_accel_deg_s2: f64,
    /// RAPID's standstill wait after a move (simulated time).
    pub settle_ms: f64,
    /// EGM cycle, send jitter and packet loss probability.
    pub egm_cycle_ms: f64,
    pub egm_jitter_ms: f64,
    pub egm_loss: f64,
    /// The indicator's reply latency.
    pub indicator_latency_ms: f64,
    /// Times (s after the start) at which the indicator's port vanishes, and for how long.
    pub indicator_vanish_at_s: Vec<f64>,
    pub indicator_vanish_for_s: f64,
    /// Every this many seconds (0 = never) the RWS server answers the next requests with 503.
    pub rws_busy_every_s: f64,
    pub rws_busy_replies: u32,
    /// The simulated controller's RWS: 1 (IRC5: HTTP, digest) or 2 (OmniCore: HTTPS with a
    /// self-signed certificate, basic authentication, edit mastership).
    pub rws_version: u8,
    /// What the simulated CalibStep module reports as `done` after a move: "copy" (the
    /// command it copied before moving, as `config/rapid/CalibStep.mod` does) or "shared"
    /// (the shared variable after the move: the module's old flaw, for tests).
    pub calibstep_reports: String,
    pub seed: u64,
}

impl Default for SimTable {
    fn default() -> Self {
        SimTable {
            true_robot: "table4".into(),
            true_anchor_mm: [420.0, -380.0, 12.0],
            true_tool_mm: [1.5, -2.0, 35.0],
            true_compliance_mdeg_per_m: Vec::new(),
            true_harmonic_deg: Vec::new(),
            cable_zero_mm: 150.0,
            cable_noise_mm: 0.01,
            joint_noise_deg: 0.001,
            time_scale: 80.0,
            joint_speed_deg_s: 250.0,
            joint_accel_deg_s2: 1000.0,
            settle_ms: 200.0,
            egm_cycle_ms: 4.0,
            egm_jitter_ms: 0.0,
            egm_loss: 0.0,
            indicator_latency_ms: 1.0,
            indicator_vanish_at_s: Vec::new(),
            indicator_vanish_for_s: 5.0,
            rws_busy_every_s: 0.0,
            calibstep_reports: "copy".into(),
            rws_busy_replies: 2,
            rws_version: 1,
            seed: 1,
        }
    }
}

impl SimTable {
    /// Every figure of the simulation with its bounds (lowest, highest).
    fn bounded(&self) -> [(&'static str, f64, f64, f64); 11] {
        [
            ("time_scale", self.time_scale, 0.01, 1000.0),
            ("joint_speed_deg_s", self.joint_speed_deg_s, 0.1, 10_000.0),
            (
                "joint_accel_deg_s2",
                self.joint_accel_deg_s2,
                0.1,
                100_000.0,
            ),
            ("egm_cycle_ms", self.egm_cycle_ms, 1.0, 1000.0),
            ("cable_noise_mm", self.cable_noise_mm, 0.0, 100.0),
            ("joint_noise_deg", self.joint_noise_deg, 0.0, 10.0),
            ("settle_ms", self.settle_ms, 0.0, 60_000.0),
            ("egm_jitter_ms", self.egm_jitter_ms, 0.0, 1000.0),
            (
                "indicator_latency_ms",
                self.indicator_latency_ms,
                0.0,
                10_000.0,
            ),
            (
                "indicator_vanish_for_s",
                self.indicator_vanish_for_s,
                0.0,
                3600.0,
            ),
            ("rws_busy_every_s", self.rws_busy_every_s, 0.0, 1e6),
        ]
    }

    pub fn validate(&self) -> Result<(), KeyError> {
        for (k, v, lo, hi) in self.bounded() {
            within(&format!("[sim] {k}"), v, lo, hi)?;
        }
        for &at in &self.indicator_vanish_at_s {
            within("[sim] indicator_vanish_at_s", at, 0.0, 1e6)?;
        }
        within(
            "[sim] rws_busy_replies",
            f64::from(self.rws_busy_replies),
            0.0,
            1000.0,
        )?;
        let errors = self
            .true_compliance_mdeg_per_m
            .iter()
            .chain(self.true_harmonic_deg.iter().flatten());
        if let Some(v) = errors.clone().find(|v| !v.is_finite()) {
            return Err(format!("[sim] true joint errors: {v} is not finite").into());
        }
        if let Some(v) = errors.into_iter().find(|v| v.abs() > 1000.0) {
            return Err(
                format!("[sim] true joint errors: {v} is beyond 1000 (mdeg/m or deg)").into(),
            );
        }
        if !matches!(self.calibstep_reports.as_str(), "copy" | "shared") {
            return Err(format!(
                "[sim] calibstep_reports: {:?} (copy or shared)",
                self.calibstep_reports
            )
            .into());
        }
        if !matches!(self.rws_version, 1 | 2) {
            return Err(format!("[sim] rws_version: {} (1 or 2)", self.rws_version).into());
        }
        if !(0.0..1.0).contains(&self.egm_loss) {
            return Err(format!("[sim] egm_loss: {} (0 to below 1)", self.egm_loss).into());
        }
        Ok(())
    }
}

impl SimTable {
    /// The true robot file with the table's joint errors applied over the file's own.
    pub fn with_joint_errors(
        &self,
        mut robot: cablecal_model::robot::RobotFile,
    ) -> cablecal_model::robot::RobotFile {
        for (j, &c) in robot
            .joints
            .iter_mut()
            .zip(&self.true_compliance_mdeg_per_m)
        {
            j.compliance_mdeg_per_m = c;
        }
        for (j, h) in robot.joints.iter_mut().zip(&self.true_harmonic_deg) {
            j.harmonic_sin_deg = h[0];
            j.harmonic_cos_deg = h[1];
        }
        robot
    }
}

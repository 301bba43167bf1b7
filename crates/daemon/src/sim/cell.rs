//! The whole simulated cell of `acquire --sim`: the simulated controller (EGM to the
//! daemon's port, RWS 1.0 on a free loopback port) and the simulated indicator on a
//! pseudo-terminal, whose readings are the true cable length at the robot's true joints
//! (true kinematics, anchor and attachment point) minus the cable's zero, plus noise.
//! Scheduled faults (port vanishing, RWS busy) are injected here.

use super::options::SimTable;
use super::robot::{CalibStepReports, SimRobot, SimRobotOptions};
use super::truth::TrueRobot;
use crate::cell::motion::JointLimits;
use crate::error::AcquireError;
use cablecal_model::rng::Rng;
use drawstring::IndicatorConfig;
use drawstring::sim::{SimIndicator, SimOptions, ValueSource};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// A running simulated cell.
pub struct SimCell {
    pub robot: SimRobot,
    pub indicator: SimIndicator,
    pub truth: Arc<TrueRobot>,
    faults: Vec<tokio::task::JoinHandle<()>>,
    _dir: tempfile::TempDir,
}

impl std::fmt::Debug for SimCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimCell")
            .field("port", &self.indicator.path())
            .field("rws", &self.robot.rws_addr())
            .finish()
    }
}

/// The simulated controller's settings from the `[sim]` table.
fn robot_options(sim: &SimTable) -> SimRobotOptions {
    SimRobotOptions {
        egm: abb_egm::sim::StreamOptions {
            cycle: Duration::from_secs_f64(sim.egm_cycle_ms / 1e3),
            jitter: Duration::from_secs_f64(sim.egm_jitter_ms / 1e3),
            loss: sim.egm_loss,
            seed: sim.seed,
            clock_scale: sim.time_scale,
        },
        time_scale: sim.time_scale,
        limits: JointLimits {
            speed: sim.joint_speed_deg_s,
            accel: sim.joint_accel_deg_s2,
        },
        settle_s: sim.settle_ms / 1e3,
        joint_noise_deg: sim.joint_noise_deg,
        seed: sim.seed,
        rws_version: abb_rws::version::Version::from_number(sim.rws_version).unwrap_or_default(),
        calibstep: if sim.calibstep_reports == "shared" {
            CalibStepReports::Shared
        } else {
            CalibStepReports::Copy
        },
    }
}

/// The indicator's reading: the true cable length at the robot's true joints, less the
/// cable's zero, plus noise that depends on the reading's index only (reproducible).
fn cable_source(sim: &SimTable, truth: &Arc<TrueRobot>, robot: &SimRobot) -> ValueSource {
    let joints = robot.truth();
    let (t, zero, sigma, seed) = (
        truth.clone(),
        sim.cable_zero_mm,
        sim.cable_noise_mm,
        sim.seed,
    );
    ValueSource::Function(Arc::new(move |index: u64, _| {
        let q = joints.now();
        let noise = if sigma > 0.0 {
            sigma * Rng::new(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15)).normal()
        } else {
            0.0
        };
        t.cable_length(&q) - zero + noise
    }))
}

/// The scheduled faults of `[sim]`: the indicator's port vanishing, RWS answering busy.
fn schedule_faults(
    sim: &SimTable,
    indicator: &SimIndicator,
    robot: &SimRobot,
) -> Vec<tokio::task::JoinHandle<()>> {
    let mut faults = Vec::new();
    for &at in &sim.indicator_vanish_at_s {
        let (link, span) = (indicator.vanish_handle(), sim.indicator_vanish_for_s);
        faults.push(tokio::spawn(async move {
            tokio::time::sleep(Duration::from_secs_f64(at)).await;
            tracing::info!(seconds = span, "simulation: the indicator's port vanishes");
            link.vanish(Duration::from_secs_f64(span));
        }));
    }
    if sim.rws_busy_every_s > 0.0
        && let Some(rws) = robot.rws().cloned()
    {
        let (every, n) = (sim.rws_busy_every_s, sim.rws_busy_replies);
        faults.push(tokio::spawn(async move {
            loop {
                tokio::time::sleep(Duration::from_secs_f64(every)).await;
                rws.busy_for(n);
            }
        }));
    }
    faults
}

impl SimCell {
    /// Starts the cell: EGM is sent to `egm_target`; the indicator serves `indicator`'s
    /// register map. Must run inside a tokio runtime.
    pub async fn start(
        sim: &SimTable,
        egm_target: SocketAddr,
        indicator: &IndicatorConfig,
    ) -> Result<SimCell, AcquireError> {
        sim.validate().map_err(AcquireError::bad)?;
        let loaded = TrueRobot::load(&sim.true_robot, sim.true_anchor_mm, sim.true_tool_mm)
            .map_err(AcquireError::bad)?;
        let truth = Arc::new(TrueRobot::of(
            sim.with_joint_errors(loaded.robot),
            sim.true_anchor_mm,
            sim.true_tool_mm,
        ));
        let loopback: SocketAddr = "127.0.0.1:0".parse().expect("address");
        let robot = SimRobot::start(egm_target, Some(loopback), robot_options(sim)).await?;
        let source = cable_source(sim, &truth, &robot);
        let dir = tempfile::Builder::new().prefix("acquire-sim-").tempdir()?;
        let dev = SimOptions {
            latency: Duration::from_secs_f64(sim.indicator_latency_ms / 1e3),
            seed: sim.seed,
            ..Default::default()
        };
        let indicator = SimIndicator::start(dir.path(), "ttySIM0", indicator.clone(), dev, source)?;
        let faults = schedule_faults(sim, &indicator, &robot);
        Ok(SimCell {
            robot,
            indicator,
            truth,
            faults,
            _dir: dir,
        })
    }

    pub fn indicator_path(&self) -> PathBuf {
        self.indicator.path().to_path_buf()
    }

    /// The RWS base URL and, for RWS 2.0, the certificate to pin (PEM).
    pub fn rws_url(&self) -> (String, Option<String>) {
        self.robot.rws_url().expect("the simulated cell serves RWS")
    }

    pub fn stop(self) {
        for f in &self.faults {
            f.abort();
        }
        self.robot.stop();
        self.indicator.stop();
    }
}

//! The simulated robot controller: the EGM stream, the RWS 1.0 server, and the behaviour of
//! `config/rapid/CalibStep.mod` (commanded targets reached by synchronised trapezoidal
//! moves, `done` set after standstill). Its joints are the true ones; what it reports
//! carries encoder noise. Its motion can run faster than real time.

use crate::cell::motion::{JointLimits, Move};
use crate::error::AcquireError;
use cablecal_model::rng::Rng;
use std::future::Future;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Settings of the simulated controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimRobotOptions {
    pub egm: abb_egm::sim::StreamOptions,
    /// Motion and settle time run this many times faster than real time.
    pub time_scale: f64,
    /// MoveAbsJ's joint speed and acceleration (simulated time).
    pub limits: JointLimits,
    /// RAPID's standstill wait before `done` is set (simulated time), s.
    pub settle_s: f64,
    /// Standard deviation of the encoder noise on reported joints, degrees.
    pub joint_noise_deg: f64,
    pub seed: u64,
    /// RWS 1.0 (HTTP, digest) or 2.0 (HTTPS with a self-signed certificate, basic).
    pub rws_version: abb_rws::version::Version,
    /// Which `done` the CalibStep module reports after a move.
    pub calibstep: CalibStepReports,
}

/// What `config/rapid/CalibStep.mod` writes to `done` when a move is finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CalibStepReports {
    /// The command it copied before the move: the module as shipped.
    #[default]
    Copy,
    /// The shared `command` as it is after the move: the module before the fix, which
    /// reports a command written during the move as done without having executed it.
    Shared,
}

impl Default for SimRobotOptions {
    fn default() -> Self {
        SimRobotOptions {
            egm: abb_egm::sim::StreamOptions::default(),
            time_scale: 1.0,
            limits: JointLimits {
                speed: 50.0,
                accel: 200.0,
            },
            settle_s: 0.2,
            joint_noise_deg: 0.0,
            seed: 1,
            rws_version: abb_rws::version::Version::V1,
            calibstep: CalibStepReports::Copy,
        }
    }
}

/// A demonstration plan for the standalone simulated robot: random poses within 80% of the
/// IRB 120's joint ranges (wrist within one turn), each reached by a synchronised
/// trapezoidal move and held for one second, then back to the start and repeated.
fn demo_plan(seed: u64, limits: JointLimits) -> Vec<(f64, Move)> {
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};
    let robot = RobotFile::parse(IRB120_NOMINAL, "built-in irb120")
        .expect("the built-in robot file parses");
    let mut rng = Rng::new(seed);
    let mut pose = vec![0.0; robot.joints.len()];
    let mut start = 0.0;
    let mut plan = Vec::new();
    for _ in 0..20 {
        let next: Vec<f64> = robot
            .joints
            .iter()
            .map(|j| {
                let (lo, hi) = (j.min_deg.max(-180.0), j.max_deg.min(180.0));
                let mid = 0.5 * (lo + hi);
                rng.range(mid - 0.4 * (hi - lo), mid + 0.4 * (hi - lo))
            })
            .collect();
        let m = Move::plan(&pose, &next, &[limits]);
        let d = m.duration();
        plan.push((start, m));
        start += d + 1.0;
        pose = next;
    }
    // Back to the first pose, so that the plan repeats without a jump.
    let home = vec![0.0; pose.len()];
    plan.push((start, Move::plan(&pose, &home, &[limits])));
    plan
}

/// Joint angles of the demonstration plan at time `t` (s) since its start, repeating.
fn plan_pose(plan: &[(f64, Move)], t: f64) -> Vec<f64> {
    let period = plan.last().map_or(1.0, |(s, m)| s + m.duration() + 1.0);
    let t = t % period;
    let idx = plan.iter().rposition(|(s, _)| *s <= t).unwrap_or(0);
    let (s, m) = &plan[idx];
    m.at(t - s).0
}

/// What the simulated controller's RAPID program is doing, in simulated time.
struct Stepper {
    opts: SimRobotOptions,
    plan: Vec<(f64, Move)>,
    epoch: Instant,
    pose: Vec<f64>,
    /// The move in progress: start time, profile and its command number.
    moving: Option<(f64, Move, u64)>,
    /// A finished move waiting out its settle time before `done` is set.
    settling: Option<(f64, u64)>,
    seen: u64,
}

impl Stepper {
    /// Advances to now: follows the demonstration plan until the first command arrives
    /// over RWS, then executes each commanded `MoveAbsJ` and sets `done`. Returns the true
    /// joints.
    fn step(&mut self, rws: Option<&abb_rws::sim::RwsSim>) -> Vec<f64> {
        let t = self.epoch.elapsed().as_secs_f64() * self.opts.time_scale;
        self.advance(t, rws)
    }

    /// The module's loop at simulated time `t`: `WaitUntil command <> done`, copy the
    /// command and the target, `MoveAbsJ`, wait for standstill, report.
    fn advance(&mut self, t: f64, rws: Option<&abb_rws::sim::RwsSim>) -> Vec<f64> {
        let module = abb_rws::client::STEP_MODULE;
        let Some(sim) = rws else {
            self.pose = plan_pose(&self.plan, t);
            return self.pose.clone();
        };
        let number = |name: &str| {
            sim.symbol(module, name)
                .and_then(|c| c.trim().parse::<f64>().ok())
                .unwrap_or(0.0) as u64
        };
        let command = number("command");
        let idle = self.moving.is_none() && self.settling.is_none();
        if idle && command != number("done") {
            let target = sim
                .symbol(module, "target")
                .and_then(|s| abb_rws::resource::parse_jointtarget_literal(&s));
            if let Some(q) = target {
                // The simulated controller has the axes it is commanded (a real one those
                // it is configured with): a seventh starts at zero like the others.
                self.pose.resize(q.len(), 0.0);
                let m = Move::plan(&self.pose, &q, &[self.opts.limits]);
                self.moving = Some((t, m, command));
            }
            self.seen = command;
        }
        if let Some((start, m, c)) = &self.moving {
            self.pose = m.at(t - start).0;
            if t - start >= m.duration() {
                self.settling = Some((t + self.opts.settle_s, *c));
                self.moving = None;
            }
        } else if let Some((at, c)) = self.settling
            && t >= at
        {
            let reported = match self.opts.calibstep {
                CalibStepReports::Copy => c,
                CalibStepReports::Shared => number("command"),
            };
            sim.set_symbol(module, "done", &reported.to_string());
            self.settling = None;
        }
        if self.seen == 0 {
            self.pose = plan_pose(&self.plan, t);
        }
        self.pose.clone()
    }
}

/// The true joint angles of a running simulated robot, readable at any moment (the
/// simulated cell computes the true cable length from them).
#[derive(Clone)]
pub struct TrueJoints {
    stepper: Arc<Mutex<Stepper>>,
    rws: Option<abb_rws::sim::RwsSim>,
}

impl std::fmt::Debug for TrueJoints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TrueJoints")
    }
}

impl TrueJoints {
    /// The joints now, degrees (noise-free).
    pub fn now(&self) -> Vec<f64> {
        match self.stepper.lock() {
            Ok(mut s) => s.step(self.rws.as_ref()),
            Err(_) => vec![0.0; 6],
        }
    }
}

/// A running simulated controller.
pub struct SimRobot {
    stream: abb_egm::sim::EgmStream,
    rws: Option<abb_rws::sim::RwsSim>,
    truth: TrueJoints,
}

impl std::fmt::Debug for SimRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimRobot")
            .field("rws", &self.rws_addr())
            .finish()
    }
}

/// Serves RWS at `addr` with the stepper's joints and the step module's variables at rest.
async fn serve_rws(
    addr: SocketAddr,
    stepper: &Arc<Mutex<Stepper>>,
    opts: SimRobotOptions,
) -> Result<abb_rws::sim::RwsSim, AcquireError> {
    let s = stepper.clone();
    let joints: abb_rws::sim::JointsFn = Arc::new(move || {
        let q = s.lock().map(|s| s.pose.clone()).unwrap_or_default();
        std::array::from_fn(|k| q.get(k).copied().unwrap_or(0.0))
    });
    let opts = abb_rws::sim::RwsSimOptions {
        joints,
        version: opts.rws_version,
        ..Default::default()
    };
    let sim = abb_rws::sim::RwsSim::start(addr, opts)
        .await
        .map_err(|e| AcquireError::failed(format!("cannot serve RWS on {addr}"), e))?;
    let module = abb_rws::client::STEP_MODULE;
    sim.set_symbol(module, "command", "0");
    sim.set_symbol(module, "done", "0");
    sim.set_symbol(
        module,
        "target",
        &abb_rws::resource::jointtarget_literal(&[0.0; 6]).unwrap_or_default(),
    );
    Ok(sim)
}

impl SimRobot {
    /// Streams EGM feedback to `target` and, with `rws`, serves RWS 1.0 there (factory
    /// account "Default User" / "robotics") with the pose-stepping variables of
    /// `config/rapid/CalibStep.mod`. Must run inside a tokio runtime.
    pub async fn start(
        target: SocketAddr,
        rws: Option<SocketAddr>,
        opts: SimRobotOptions,
    ) -> Result<SimRobot, AcquireError> {
        let stepper = Arc::new(Mutex::new(Stepper {
            opts,
            plan: demo_plan(opts.seed, opts.limits),
            epoch: Instant::now(),
            pose: vec![0.0; 6],
            moving: None,
            settling: None,
            seen: 0,
        }));
        let server = match rws {
            Some(addr) => Some(serve_rws(addr, &stepper, opts).await?),
            None => None,
        };
        let truth = TrueJoints {
            stepper,
            rws: server.clone(),
        };
        let t = truth.clone();
        let noise = Mutex::new(Rng::new(opts.seed ^ 0x5EED_E6C0));
        let sigma = opts.joint_noise_deg;
        let joints: abb_egm::sim::JointSource = Arc::new(move |_t: Duration| {
            let planned = t.now();
            let measured = match noise.lock() {
                Ok(mut rng) if sigma > 0.0 => {
                    planned.iter().map(|q| q + sigma * rng.normal()).collect()
                }
                _ => planned.clone(),
            };
            (measured, planned)
        });
        let stream = abb_egm::sim::EgmStream::start(target, opts.egm, joints)
            .map_err(|e| AcquireError::failed(format!("cannot stream EGM to {target}"), e))?;
        Ok(SimRobot {
            stream,
            rws: server,
            truth,
        })
    }

    pub fn rws_addr(&self) -> Option<SocketAddr> {
        self.rws.as_ref().map(|s| s.addr())
    }

    /// RWS base URL (`http://` or `https://`) and, for HTTPS, the certificate to trust.
    pub fn rws_url(&self) -> Option<(String, Option<String>)> {
        self.rws
            .as_ref()
            .map(|s| (s.url(), s.cert_pem().map(str::to_string)))
    }

    pub fn rws(&self) -> Option<&abb_rws::sim::RwsSim> {
        self.rws.as_ref()
    }

    /// The true joints, readable from other threads.
    pub fn truth(&self) -> TrueJoints {
        self.truth.clone()
    }

    /// EGM datagrams sent and deliberately dropped so far.
    pub fn egm_counts(&self) -> (u64, u64) {
        (self.stream.sent(), self.stream.dropped())
    }

    pub fn stop(self) {
        self.stream.stop();
    }
}

/// `acquire sim-robot`: runs the simulated controller (real-time motion, no noise) until
/// `shutdown`; `ready` gets the RWS URL and, for RWS 2.0, its certificate (PEM).
pub async fn run_sim_robot(
    target: SocketAddr,
    rws: Option<SocketAddr>,
    rws_version: abb_rws::version::Version,
    ready: impl FnOnce(Option<(String, Option<String>)>),
    shutdown: impl Future<Output = ()>,
) -> Result<(), AcquireError> {
    let opts = SimRobotOptions {
        rws_version,
        ..SimRobotOptions::default()
    };
    let robot = SimRobot::start(target, rws, opts).await?;
    ready(robot.rws_url());
    shutdown.await;
    robot.stop();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use abb_rws::client::STEP_MODULE;
    use abb_rws::resource::jointtarget_literal;

    /// The module's loop, stepped in simulated time: pose 1 is commanded, and pose 2 is
    /// written while the robot still moves to pose 1 (a give-up, or a daemon restart).
    /// Returns the pose the robot stands at when `done` first reports command 2.
    async fn pose_when_two_is_done(reports: CalibStepReports) -> Vec<f64> {
        let opts = abb_rws::sim::RwsSimOptions {
            joints: Arc::new(|| [0.0; 6]),
            ..Default::default()
        };
        let sim = abb_rws::sim::RwsSim::start("127.0.0.1:0".parse().unwrap(), opts)
            .await
            .unwrap();
        let (a, b) = (
            [10.0, 0.0, 0.0, 0.0, 30.0, 0.0],
            [-20.0, 5.0, 0.0, 0.0, 40.0, 0.0],
        );
        sim.set_symbol(STEP_MODULE, "done", "0");
        sim.set_symbol(STEP_MODULE, "target", &jointtarget_literal(&a).unwrap());
        sim.set_symbol(STEP_MODULE, "command", "1");
        let mut st = Stepper {
            opts: SimRobotOptions {
                calibstep: reports,
                ..SimRobotOptions::default()
            },
            plan: demo_plan(
                1,
                JointLimits {
                    speed: 50.0,
                    accel: 200.0,
                },
            ),
            epoch: Instant::now(),
            pose: vec![0.0, 0.0, 0.0, 0.0, 30.0, 0.0],
            moving: None,
            settling: None,
            seen: 0,
        };
        st.advance(0.0, Some(&sim));
        assert!(st.moving.is_some(), "the move to pose 1 started");
        st.advance(0.1, Some(&sim));
        sim.set_symbol(STEP_MODULE, "target", &jointtarget_literal(&b).unwrap());
        sim.set_symbol(STEP_MODULE, "command", "2");
        for k in 2..2000 {
            let pose = st.advance(k as f64 * 0.05, Some(&sim));
            if sim.symbol(STEP_MODULE, "done").as_deref() == Some("2") {
                return pose;
            }
        }
        panic!("command 2 never reported done");
    }

    fn near(p: &[f64], q: &[f64]) -> bool {
        p.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-6)
    }

    #[tokio::test]
    async fn a_command_written_during_a_move_is_executed_before_it_is_reported_done() {
        let b = [-20.0, 5.0, 0.0, 0.0, 40.0, 0.0];
        assert!(near(
            &pose_when_two_is_done(CalibStepReports::Copy).await,
            &b
        ));
    }

    #[tokio::test]
    async fn the_old_module_reported_it_done_at_the_previous_pose() {
        let a = [10.0, 0.0, 0.0, 0.0, 30.0, 0.0];
        let pose = pose_when_two_is_done(CalibStepReports::Shared).await;
        assert!(
            near(&pose, &a),
            "{pose:?}: the flaw the daemon's target check catches"
        );
    }
}

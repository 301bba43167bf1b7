//! The simulated robot controller run by `acquire sim-robot`: the EGM stream, the RWS 1.0
//! server, and the behaviour of `config/rapid/CalibStep.mod` (commanded targets reached by
//! synchronised trapezoidal moves, `done` set after standstill).

use std::future::Future;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A demonstration plan for the standalone simulated robot: random poses within 80% of the
/// IRB 120's joint ranges (wrist within one turn), each reached by a synchronised
/// trapezoidal move (50 deg/s, 200 deg/s^2) and held for one second, then back to the
/// start and repeated.
fn demo_plan(seed: u64) -> Vec<(f64, crate::cell::motion::Move)> {
    use crate::calib::rng::Rng;
    use crate::calib::robot::{IRB120_NOMINAL, RobotFile};
    use crate::cell::motion::{JointLimits, Move};
    let robot = RobotFile::parse(IRB120_NOMINAL, "built-in irb120")
        .expect("the built-in robot file parses");
    let mut rng = Rng::new(seed);
    let limits = [JointLimits {
        speed: 50.0,
        accel: 200.0,
    }];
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
        let m = Move::plan(&pose, &next, &limits);
        let d = m.duration();
        plan.push((start, m));
        start += d + 1.0;
        pose = next;
    }
    // Back to the first pose, so that the plan repeats without a jump.
    let home = vec![0.0; pose.len()];
    plan.push((start, Move::plan(&pose, &home, &limits)));
    plan
}

/// Joint angles of the demonstration plan at time `t` (s) since its start, repeating.
fn plan_pose(plan: &[(f64, crate::cell::motion::Move)], t: f64) -> Vec<f64> {
    let period = plan.last().map_or(1.0, |(s, m)| s + m.duration() + 1.0);
    let t = t % period;
    let idx = plan.iter().rposition(|(s, _)| *s <= t).unwrap_or(0);
    let (s, m) = &plan[idx];
    m.at(t - s).0
}

/// What the simulated controller's RAPID program (`config/rapid/CalibStep.mod`) is doing.
struct Stepper {
    pose: Vec<f64>,
    /// The move in progress: start time, profile and its command number.
    moving: Option<(f64, crate::cell::motion::Move, u64)>,
    /// A finished move waiting out its settle time before `done` is set.
    settling: Option<(f64, u64)>,
    seen: u64,
}

/// Standstill wait after a move before RAPID reports it done (as `WaitRob \ZeroSpeed`).
const SETTLE_S: f64 = 0.2;

impl Stepper {
    /// Advances to time `t` (s): follows the demonstration plan until the first command
    /// arrives over RWS, then executes each commanded `MoveAbsJ` and sets `done`.
    fn step(
        &mut self,
        t: f64,
        plan: &[(f64, crate::cell::motion::Move)],
        rws: Option<&abb_rws::sim::RwsSim>,
    ) -> Vec<f64> {
        use crate::cell::motion::{JointLimits, Move};
        let module = abb_rws::client::STEP_MODULE;
        if let Some(sim) = rws {
            let command = sim
                .symbol(module, "command")
                .and_then(|c| c.trim().parse::<f64>().ok())
                .unwrap_or(0.0) as u64;
            if command > self.seen && self.moving.is_none() {
                let target = sim
                    .symbol(module, "target")
                    .and_then(|s| abb_rws::resource::parse_jointtarget_literal(&s));
                if let Some(q) = target {
                    let m = Move::plan(
                        &self.pose,
                        &q,
                        &[JointLimits {
                            speed: 50.0,
                            accel: 200.0,
                        }],
                    );
                    self.moving = Some((t, m, command));
                    self.settling = None;
                }
                self.seen = command;
            }
            if let Some((start, m, c)) = &self.moving {
                self.pose = m.at(t - start).0;
                if t - start >= m.duration() {
                    self.settling = Some((t + SETTLE_S, *c));
                    self.moving = None;
                }
            } else if let Some((at, c)) = self.settling
                && t >= at
            {
                sim.set_symbol(module, "done", &c.to_string());
                self.settling = None;
            }
            if self.seen > 0 {
                return self.pose.clone();
            }
        }
        self.pose = plan_pose(plan, t);
        self.pose.clone()
    }
}

/// Streams simulated EGM feedback to `target` and, with `rws`, serves RWS 1.0 there
/// (factory account "Default User" / "robotics") with the pose-stepping variables of
/// `config/rapid/CalibStep.mod`, until `shutdown`. The joints follow the demonstration plan
/// (see `demo_plan`) until the first pose is commanded. `ready` gets the RWS address.
pub async fn run_sim_robot(
    target: std::net::SocketAddr,
    rws: Option<std::net::SocketAddr>,
    ready: impl FnOnce(Option<std::net::SocketAddr>),
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<()> {
    let plan = Arc::new(demo_plan(1));
    let epoch = Instant::now();
    let pose = Arc::new(std::sync::Mutex::new(vec![0.0; 6]));
    let server = match rws {
        Some(addr) => {
            let shared = pose.clone();
            let joints: abb_rws::sim::JointsFn = Arc::new(move || {
                let q = shared.lock().map(|q| q.clone()).unwrap_or_default();
                std::array::from_fn(|k| q.get(k).copied().unwrap_or(0.0))
            });
            let opts = abb_rws::sim::RwsSimOptions {
                joints,
                ..Default::default()
            };
            let sim = abb_rws::sim::RwsSim::start(addr, opts)
                .await
                .map_err(|e| anyhow::anyhow!("cannot serve RWS on {addr}: {e}"))?;
            let module = abb_rws::client::STEP_MODULE;
            sim.set_symbol(module, "command", "0");
            sim.set_symbol(module, "done", "0");
            sim.set_symbol(
                module,
                "target",
                &abb_rws::resource::jointtarget_literal(&[0.0; 6]),
            );
            Some(sim)
        }
        None => None,
    };
    let stepper = Arc::new(std::sync::Mutex::new(Stepper {
        pose: vec![0.0; 6],
        moving: None,
        settling: None,
        seen: 0,
    }));
    let (p, rws_sim, shared) = (plan.clone(), server.clone(), pose.clone());
    let joints: abb_egm::sim::JointSource = Arc::new(move |_t: Duration| {
        let t = epoch.elapsed().as_secs_f64();
        let q = match stepper.lock() {
            Ok(mut s) => s.step(t, &p, rws_sim.as_ref()),
            Err(_) => plan_pose(&p, t),
        };
        if let Ok(mut shared) = shared.lock() {
            shared.clone_from(&q);
        }
        (q.clone(), q)
    });
    let stream =
        abb_egm::sim::EgmStream::start(target, abb_egm::sim::StreamOptions::default(), joints)?;
    ready(server.as_ref().map(|s| s.addr()));
    shutdown.await;
    stream.stop();
    Ok(())
}

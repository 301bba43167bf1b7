//! The measurement run: command each pose, wait for RAPID's done, let the window logic
//! measure it (again, while disturbed), store the point, and log every raw message on the
//! way. The loop owns all decisions; the devices are event sources (`streams`). It stops
//! when the plan is done or, after `shutdown` resolves, once the current pose is finished.

use super::clock::ClockSync;
use super::recorder::{FileHead, RecordError, Recorder, RecorderOptions, split_path};
use super::records::{
    DisturbanceMsg, EgmMsg, FaultMsg, LengthMsg, PointMsg, ProgressMsg, RunMsg, StepMsg, Topic,
};
use super::streams::{Counters, Event, StepEvent, spawn_egm, spawn_indicator, spawn_stepper};
use super::window::{EgmSample, LengthSample, Measurer, Outcome, WindowOptions};
use abb_egm::{EgmReceiver, SeqEvent};
use abb_rws::client::RwsClient;
use drawstring::{Indicator, Stamp};
use std::future::Future;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// Everything the run needs besides the devices.
#[derive(Debug, Clone)]
pub struct RunSetup {
    pub session: String,
    pub poses: Vec<Vec<f64>>,
    /// Index of the first pose to measure (after a resume).
    pub first_pose: usize,
    pub resumed_from: Option<String>,
    pub window: WindowOptions,
    pub move_timeout: Duration,
    pub pose_timeout: Duration,
    /// How long to wait for the first EGM message and indicator reading.
    pub startup_timeout: Duration,
    pub output: PathBuf,
    pub recorder: RecorderOptions,
    pub head: FileHead,
    pub robot_toml: String,
    pub unit: String,
    /// Guesses of the cable attachment point and anchor (recorded for the calibration).
    pub tool_mm: [f64; 3],
    pub anchor_mm: [f64; 3],
}

/// The connected devices, with names for error messages.
pub struct Devices {
    pub egm: EgmReceiver,
    pub egm_name: String,
    pub indicator: Indicator,
    pub indicator_name: String,
    pub rws: RwsClient,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub points: usize,
    pub poses_failed: usize,
    pub remeasured: u64,
    pub files: Vec<PathBuf>,
    /// Stopped by the shutdown signal before the plan was done.
    pub interrupted: bool,
}

/// Why a run could not go on.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A device is missing or silent (not a transient fault).
    #[error("{0}")]
    Device(String),
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// Hooks for the terminal, the journal and systemd.
pub trait RunObserver {
    fn ready(&mut self, _file: &Path) {}
    fn point(&mut self, _point: &PointMsg, _wall_ns: u64, _progress: &ProgressMsg) {}
    fn progress(&mut self, _progress: &ProgressMsg) {}
    /// Every acquisition loop made progress since the last call (for the watchdog).
    fn alive(&mut self) {}
    fn stopping(&mut self) {}
    fn file_finished(&mut self, _path: &Path) {}
}

/// The loop's own state.
struct Run<'a> {
    setup: &'a RunSetup,
    rec: Recorder,
    file_index: u32,
    measurer: Measurer,
    clock: ClockSync,
    counters: Arc<Counters>,
    commands: mpsc::UnboundedSender<(usize, [f64; 6])>,
    pose: usize,
    attempt: u32,
    pose_started: Instant,
    retry_at: Option<Instant>,
    points: usize,
    poses_failed: usize,
    remeasured: u64,
    started: Instant,
    events_seen: (u64, u64),
    readings: u64,
}

/// The `/run` message at the head of file `file_index`, whose first pose is `first_pose`.
fn run_msg(setup: &RunSetup, file_index: u32, first_pose: usize) -> RunMsg {
    RunMsg {
        session: setup.session.clone(),
        software_version: env!("CARGO_PKG_VERSION").into(),
        file_index,
        first_pose,
        poses_deg: setup.poses.clone(),
        window: setup.window,
        resumed_from: setup.resumed_from.clone(),
        robot_toml: setup.robot_toml.clone(),
        tool_mm: Some(setup.tool_mm),
        anchor_mm: Some(setup.anchor_mm),
    }
}

fn target_of(q: &[f64]) -> [f64; 6] {
    std::array::from_fn(|k| q.get(k).copied().unwrap_or(0.0))
}

impl Run<'_> {
    fn run_msg(&self) -> RunMsg {
        run_msg(self.setup, self.file_index, self.pose)
    }

    fn open(setup: &RunSetup, index: u32, run: &RunMsg) -> Result<Recorder, RecordError> {
        let mut rec = Recorder::create(
            &split_path(&setup.output, index),
            setup.recorder.clone(),
            &setup.head,
        )?;
        let now = Stamp::now().wall_ns;
        rec.write(Topic::Run, now, now, run)?;
        rec.flush()?;
        Ok(rec)
    }

    fn command(&mut self) {
        let q = target_of(&self.setup.poses[self.pose]);
        let _ = self.commands.send((self.pose, q));
        self.retry_at = None;
    }

    fn total(&self) -> usize {
        self.setup.poses.len() - self.setup.first_pose
    }

    fn progress(&self) -> ProgressMsg {
        let done = self.points + self.poses_failed;
        let secs = self.started.elapsed().as_secs_f64();
        let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
        let left = self.total().saturating_sub(done);
        ProgressMsg {
            done: self.points,
            total: self.total(),
            rate_per_s: rate,
            eta_s: (rate > 0.0).then(|| left as f64 / rate),
        }
    }

    fn log<T: serde::Serialize>(
        &mut self,
        topic: Topic,
        at: Stamp,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.rec.write(topic, at.wall_ns, at.wall_ns, msg)
    }

    fn step_msg(
        &mut self,
        pose: usize,
        command: u64,
        event: &str,
        at: Stamp,
        message: Option<String>,
    ) -> Result<(), RecordError> {
        let msg = StepMsg {
            pose_index: pose,
            command,
            event: event.into(),
            target_deg: self.setup.poses[pose].clone(),
            t_mono_ns: at.mono_ns,
            message,
        };
        self.log(Topic::Step, at, &msg)
    }

    /// The current pose is finished (stored or given up): on to the next.
    fn next_pose(&mut self) {
        self.pose += 1;
        self.attempt = 0;
        self.pose_started = Instant::now();
        if self.pose < self.setup.poses.len() {
            self.command();
        }
    }

    fn give_up(&mut self, why: &str) -> Result<(), RecordError> {
        tracing::warn!(pose = self.pose, reason = why, "pose given up");
        self.step_msg(self.pose, 0, "given_up", Stamp::now(), Some(why.into()))?;
        self.poses_failed += 1;
        self.measurer.cancel();
        self.next_pose();
        Ok(())
    }

    fn on_event(&mut self, ev: Event) -> Result<(), RecordError> {
        match ev {
            Event::Egm(r) => {
                self.events_seen.0 += 1;
                let s = &r.sample;
                let msg = EgmMsg {
                    seq: s.seqno,
                    tm_ms: s.tm_ms,
                    t_mono_ns: r.received.mono_ns,
                    robot_time_s: s.robot_time_s,
                    joints_deg: s.joints_deg.clone(),
                    planned_deg: s.planned_deg.clone(),
                    motor: format!("{:?}", s.motor),
                    rapid: format!("{:?}", s.rapid),
                    mci: format!("{:?}", s.mci),
                    gap_before: matches!(r.event, SeqEvent::Gap(_) | SeqEvent::Reset),
                };
                let publish = s
                    .robot_time_s
                    .filter(|t| t.is_finite() && *t > 0.0)
                    .map_or(r.received.wall_ns, |t| (t * 1e9) as u64);
                self.rec
                    .write(Topic::Egm, r.received.wall_ns, publish, &msg)?;
                if let Some(t) = s.robot_time_s {
                    self.clock.push(r.received.wall_ns as f64 / 1e9, t);
                }
                self.measurer.push_egm(EgmSample {
                    mono_ns: r.received.mono_ns,
                    seq: s.seqno,
                    gap_before: msg.gap_before,
                    joints_deg: msg.joints_deg,
                    robot_time_s: s.robot_time_s,
                });
            }
            Event::Reading(r) => {
                self.events_seen.1 += 1;
                self.readings += 1;
                let sample = r.sample();
                let msg = LengthMsg {
                    seq: r.seq,
                    value: r.value,
                    unit: self.setup.unit.clone(),
                    registers: r.registers.clone(),
                    sent_mono_ns: r.sent.mono_ns,
                    received_mono_ns: r.received.mono_ns,
                    sample_mono_ns: sample.mono_ns,
                };
                self.rec
                    .write(Topic::Length, r.received.wall_ns, sample.wall_ns, &msg)?;
                self.measurer.push_length(LengthSample {
                    mono_ns: sample.mono_ns,
                    value: r.value,
                });
            }
            Event::Fault { from, to, fault } => {
                self.events_seen.1 += 1;
                let kind = match &fault {
                    drawstring::Fault::Timeout => "timeout",
                    drawstring::Fault::BadCrc => "bad_crc",
                    drawstring::Fault::Exception(_) => "exception",
                    drawstring::Fault::InvalidStatus { .. } => "invalid_status",
                    drawstring::Fault::PortLost(_) => "port_lost",
                };
                let msg = FaultMsg {
                    kind: kind.into(),
                    message: fault.to_string(),
                    from_mono_ns: from.mono_ns,
                    to_mono_ns: to.mono_ns,
                };
                self.log(Topic::Fault, to, &msg)?;
                self.measurer
                    .push_fault(from.mono_ns, to.mono_ns, kind.into());
            }
            Event::Step(step) => self.on_step(step)?,
        }
        Ok(())
    }

    fn on_step(&mut self, step: StepEvent) -> Result<(), RecordError> {
        match step {
            StepEvent::Commanded { pose, command, at } => {
                self.step_msg(pose, command, "commanded", at, None)?;
            }
            StepEvent::Done { pose, command, at } => {
                self.step_msg(pose, command, "done", at, None)?;
                if pose == self.pose {
                    self.measurer.begin(at.mono_ns);
                }
            }
            StepEvent::Timeout { pose, command, at } => {
                self.step_msg(pose, command, "timeout", at, None)?;
                if pose == self.pose {
                    self.retry_at = Some(Instant::now());
                }
            }
            StepEvent::Failed { pose, at, message } => {
                tracing::warn!(pose, error = %message, "pose command failed; retrying");
                self.step_msg(pose, 0, "failed", at, Some(message))?;
                if pose == self.pose {
                    self.retry_at = Some(Instant::now() + Duration::from_millis(200));
                }
            }
        }
        Ok(())
    }

    fn on_outcome(&mut self, o: Outcome, obs: &mut dyn RunObserver) -> Result<(), RecordError> {
        let now = Stamp::now();
        match o {
            Outcome::Point(measured) => {
                let msg = PointMsg {
                    index: self.points,
                    pose_index: self.pose,
                    session: self.setup.session.clone(),
                    attempt: self.attempt,
                    measured,
                };
                self.log(Topic::Point, now, &msg)?;
                self.points += 1;
                obs.point(&msg, now.wall_ns, &self.progress());
                self.next_pose();
            }
            Outcome::Disturbed(reason) => {
                tracing::debug!(
                    pose = self.pose,
                    ?reason,
                    "window disturbed; measuring again"
                );
                let msg = DisturbanceMsg {
                    pose_index: self.pose,
                    attempt: self.attempt,
                    reason: &reason,
                };
                self.rec
                    .write(Topic::Disturbance, now.wall_ns, now.wall_ns, &msg)?;
                self.remeasured += 1;
                self.attempt += 1;
            }
        }
        Ok(())
    }

    fn diagnostics(&mut self) -> Result<(), RecordError> {
        let egm = self.counters.egm.lock().map(|c| *c).unwrap_or_default();
        let ind = self
            .counters
            .indicator
            .lock()
            .map(|c| *c)
            .unwrap_or_default();
        let rws = self.counters.rws.lock().map(|c| *c).unwrap_or_default();
        let msg = serde_json::json!({
            "egm": {
                "received": egm.seq.received, "lost": egm.seq.lost, "gaps": egm.seq.gaps,
                "resets": egm.seq.resets, "stale": egm.stale, "wrong_source": egm.wrong_source,
                "malformed": egm.malformed, "oversized": egm.oversized,
            },
            "indicator": {
                "timeouts": ind.timeouts, "bad_crc": ind.bad_crc, "exceptions": ind.exceptions,
                "invalid_status": ind.invalid_status, "port_lost": ind.port_lost,
                "reopens": ind.reopens, "garbage_events": ind.garbage_events,
                "garbage_bytes": ind.garbage_bytes, "resyncs": ind.resyncs,
            },
            "rws": {
                "requests": rws.requests, "handshakes": rws.handshakes,
                "reauthentications": rws.reauthentications, "busy_backoffs": rws.busy_backoffs,
            },
            "points": self.points,
            "remeasured": self.remeasured,
            "poses_failed": self.poses_failed,
        });
        self.log(Topic::Diagnostics, Stamp::now(), &msg)?;
        if let Some(c) = self.clock.estimate() {
            self.log(Topic::Clock, Stamp::now(), &c)?;
        }
        Ok(())
    }

    fn split(&mut self, obs: &mut dyn RunObserver) -> Result<(), RecordError> {
        self.diagnostics()?;
        let done = self.rec.finish()?;
        obs.file_finished(&done);
        let mut finished = std::mem::take(&mut self.rec.finished);
        self.file_index += 1;
        self.rec = Self::open(self.setup, self.file_index, &self.run_msg())?;
        finished.append(&mut self.rec.finished);
        self.rec.finished = finished;
        Ok(())
    }
}

/// Runs the plan from `setup.first_pose` to the end, or until `shutdown` and the current
/// pose are done.
pub async fn run(
    setup: &RunSetup,
    devices: Devices,
    shutdown: impl Future<Output = ()>,
    obs: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    let (tx, mut rx) = mpsc::unbounded_channel();
    let counters = Arc::new(Counters::default());
    let (cmd_tx, cmd_rx) = mpsc::unbounded_channel();
    let tasks = [
        spawn_egm(devices.egm, tx.clone(), counters.clone()),
        spawn_indicator(devices.indicator, tx.clone(), counters.clone()),
    ];
    let stepper = spawn_stepper(
        devices.rws,
        cmd_rx,
        tx,
        setup.move_timeout,
        counters.clone(),
    );
    let first = run_msg(setup, 0, setup.first_pose);
    let rec = Run::open(setup, 0, &first)?;
    let mut run = Run {
        setup,
        rec,
        file_index: 0,
        measurer: Measurer::new(setup.window),
        clock: ClockSync::default(),
        counters,
        commands: cmd_tx,
        pose: setup.first_pose,
        attempt: 0,
        pose_started: Instant::now(),
        retry_at: None,
        points: 0,
        poses_failed: 0,
        remeasured: 0,
        started: Instant::now(),
        events_seen: (0, 0),
        readings: 0,
    };
    let result = drive(
        &mut run,
        &mut rx,
        devices.egm_name,
        devices.indicator_name,
        shutdown,
        obs,
    )
    .await;
    for t in tasks {
        t.abort();
    }
    let interrupted = match result {
        Ok(i) => i,
        Err(e) => {
            let _ = run.rec.finish();
            return Err(e);
        }
    };
    run.diagnostics()?;
    let last = run.rec.finish()?;
    obs.file_finished(&last);
    let files = run.rec.finished.clone();
    let summary = RunSummary {
        points: run.points,
        poses_failed: run.poses_failed,
        remeasured: run.remeasured,
        files,
        interrupted,
    };
    // Dropping the run closes the command channel: the stepper logs out and ends.
    drop(run);
    let _ = tokio::time::timeout(Duration::from_secs(2), stepper).await;
    Ok(summary)
}

/// The event loop proper; returns whether it was interrupted.
async fn drive(
    run: &mut Run<'_>,
    rx: &mut mpsc::UnboundedReceiver<Event>,
    egm_name: String,
    indicator_name: String,
    shutdown: impl Future<Output = ()>,
    obs: &mut dyn RunObserver,
) -> Result<bool, RunError> {
    // Startup: both streams must speak before the first pose is commanded.
    let deadline = tokio::time::Instant::now() + run.setup.startup_timeout;
    let mut last_fault = String::from("none");
    while run.events_seen.0 == 0 || run.readings == 0 {
        let ev = match tokio::time::timeout_at(deadline, rx.recv()).await {
            Ok(Some(ev)) => ev,
            Ok(None) => return Err(RunError::Device("device tasks ended".into())),
            Err(_) if run.events_seen.0 == 0 => {
                return Err(RunError::Device(format!(
                    "no EGM message from the controller on {egm_name} within {:?}",
                    run.setup.startup_timeout
                )));
            }
            Err(_) => {
                return Err(RunError::Device(format!(
                    "the indicator on {indicator_name} gave no reading within {:?} (last fault: {last_fault})",
                    run.setup.startup_timeout
                )));
            }
        };
        if let Event::Fault { fault, .. } = &ev {
            last_fault = fault.to_string();
        }
        run.on_event(ev)?;
    }
    obs.ready(run.rec.target());
    run.started = Instant::now();
    run.pose_started = Instant::now();
    if run.pose < run.setup.poses.len() {
        run.command();
    }
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    let mut last_report = Instant::now();
    let mut seen = run.events_seen;
    let mut stopping: Option<Instant> = None;
    tokio::pin!(shutdown);
    while run.pose < run.setup.poses.len() {
        tokio::select! {
            _ = &mut shutdown, if stopping.is_none() => {
                tracing::info!("stop requested; finishing the current pose");
                obs.stopping();
                stopping = Some(Instant::now());
            }
            ev = rx.recv() => match ev {
                Some(ev) => run.on_event(ev)?,
                None => return Err(RunError::Device("device tasks ended".into())),
            },
            _ = tick.tick() => {
                run.rec.maybe_flush()?;
                if run.retry_at.is_some_and(|t| Instant::now() >= t) {
                    run.command();
                }
                if run.pose_started.elapsed() > run.setup.pose_timeout {
                    run.give_up("pose_timeout_s passed")?;
                }
                if last_report.elapsed() >= Duration::from_secs(1) {
                    last_report = Instant::now();
                    run.diagnostics()?;
                    let p = run.progress();
                    run.log(Topic::Progress, Stamp::now(), &p)?;
                    obs.progress(&p);
                    if run.events_seen.0 > seen.0 && run.events_seen.1 > seen.1 {
                        obs.alive();
                    }
                    seen = run.events_seen;
                }
                if run.rec.should_split() {
                    run.split(obs)?;
                }
            }
        }
        let before = run.pose;
        if let Some(o) = run.measurer.poll(Stamp::now().mono_ns) {
            run.on_outcome(o, obs)?;
        }
        if let Some(since) = stopping {
            // After the stop request: end once the pose in hand is finished, or after a
            // bound (systemd's stop timeout must leave time to finish the file).
            let waited = since.elapsed();
            let idle = !run.measurer.busy() && waited > Duration::from_secs(5);
            if run.pose != before || idle || waited > Duration::from_secs(10) {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

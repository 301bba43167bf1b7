//! The measurement run: command each pose, wait for RAPID's done, let the window logic
//! measure it (again, while disturbed), store the point, and log every raw message on the
//! way. The loop owns all decisions; the devices are event sources (`streams`). It stops
//! when the plan is done or, after `shutdown` resolves, once the current pose is finished.

use super::cell_time::CellTimer;
use super::clock::ClockSync;
use super::online::Estimator;
use super::streams::{Counters, Event, spawn_egm, spawn_indicator, spawn_stepper};
use abb_egm::EgmReceiver;
use abb_rws::client::RwsClient;
use cablecal_log::measure::{Measurer, WindowOptions};
use cablecal_log::recorder::{FileHead, RecordError, RecorderOptions, split_path};
use cablecal_log::records::{CellTimeMsg, PointMsg, ProgressMsg, Topic};
use cablecal_log::writer::LogWriter;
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
    /// Tares counted in the log directory at the start.
    pub tares: u64,
    /// The pose group of each pose (see `RunMsg::pose_groups`).
    pub groups: Vec<usize>,
    /// What the Foxglove channels show (the nominal robot, cable point and anchor guess).
    pub view: view::View,
    /// The live view (`--live`) every logged message is copied to.
    pub live: Option<crate::live::LiveFeed>,
    /// When the run stops before its last pose.
    pub stop: StopRules,
}

/// When a run stops before its plan is done, besides a shutdown.
#[derive(Debug, Clone, Default)]
pub struct StopRules {
    /// At this predicted position sigma of the online calibration, mm.
    pub until_sigma_mm: Option<f64>,
    /// After this much robot time, s.
    pub max_cell_s: Option<f64>,
    /// The online calibration's robot (nominal, with the cable point and anchor guesses)
    /// and whether it models compliance; `None`: no online calibration.
    pub online: Option<(cablecal_model::robot::RobotFile, bool)>,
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
    /// The robot time the run cost.
    pub cell_time: CellTimeMsg,
    /// Why it stopped: the plan was done, the sigma target or the robot-time bound was
    /// reached, or a stop was requested.
    pub stop_reason: String,
    /// The online calibration's last predicted position sigma, mm.
    pub predicted_sigma_mm: Option<f64>,
}

impl RunSummary {
    /// A run stopped before both devices had spoken: nothing measured, no log written.
    fn stopped_before_start() -> RunSummary {
        RunSummary {
            points: 0,
            poses_failed: 0,
            remeasured: 0,
            files: Vec::new(),
            interrupted: true,
            cell_time: CellTimeMsg::default(),
            stop_reason: "stop requested before the devices answered".into(),
            predicted_sigma_mm: None,
        }
    }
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

mod state;
pub mod view;

use state::{Run, run_msg};

/// The loop's state at the start of a run.
fn new_run<'a>(
    setup: &'a RunSetup,
    rec: LogWriter,
    counters: Arc<Counters>,
    commands: mpsc::UnboundedSender<(usize, Vec<f64>)>,
) -> Run<'a> {
    Run {
        setup,
        rec,
        file_index: 0,
        measurer: Measurer::new(setup.window),
        clock: ClockSync::default(),
        counters,
        commands,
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
        view: setup.view.clone(),
        cell: CellTimer::default(),
        online: setup.stop.online.clone().and_then(|(robot, compliance)| {
            Estimator::start(robot, compliance)
                .inspect_err(|e| tracing::warn!(error = %e, "no online calibration"))
                .ok()
        }),
        measured: Vec::new(),
        last_refit: 0,
        estimate: None,
        stopped: None,
    }
}

/// The run with its log created (its first file, tapped by the live view if any).
fn open_log<'a>(
    setup: &'a RunSetup,
    counters: Arc<Counters>,
    cmd_tx: mpsc::UnboundedSender<(usize, Vec<f64>)>,
) -> Result<Run<'a>, RunError> {
    let first = run_msg(setup, 0, setup.first_pose);
    let target = split_path(&setup.output, 0);
    let mut rec = LogWriter::start(&target, setup.recorder.clone(), setup.head.clone(), &first)?;
    if let Some(live) = &setup.live {
        rec.set_tap(live.tap());
    }
    Ok(new_run(setup, rec, counters, cmd_tx))
}

/// Runs the plan from `setup.first_pose` to the end, or until `shutdown` and the current
/// pose are done. The log is created only once both streams have spoken (their first
/// messages are kept and logged); a `shutdown` before then ends the run with no log.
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
    tokio::pin!(shutdown);
    let names = (devices.egm_name, devices.indicator_name);
    let early = match wait_for_devices(setup, &mut rx, names, &mut shutdown).await {
        Ok(Some(early)) => early,
        other => {
            for t in tasks {
                t.abort();
            }
            // Closing the command channel lets the stepper log out and end.
            drop(cmd_tx);
            let _ = tokio::time::timeout(Duration::from_secs(2), stepper).await;
            return other.map(|_| RunSummary::stopped_before_start());
        }
    };
    let mut run = open_log(setup, counters, cmd_tx)?;
    let result = async {
        run.foxglove_head()?;
        for ev in early {
            run.on_event(ev)?;
        }
        drive(&mut run, &mut rx, &mut shutdown, obs).await
    }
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
    let summary = finish(&mut run, interrupted, obs)?;
    // Dropping the run closes the command channel: the stepper logs out and ends.
    drop(run);
    let _ = tokio::time::timeout(Duration::from_secs(2), stepper).await;
    Ok(summary)
}

/// The end of a run: the last `/diagnostics` (saying why the run ended, whatever ended it),
/// the files finished, and the summary.
fn finish(
    run: &mut Run<'_>,
    interrupted: bool,
    obs: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    run.stopped = Some(run.stop_reason(interrupted));
    run.diagnostics()?;
    let files = run.rec.finish()?;
    for f in &files {
        obs.file_finished(f);
    }
    Ok(RunSummary {
        points: run.points,
        poses_failed: run.poses_failed,
        remeasured: run.remeasured,
        files,
        interrupted,
        cell_time: run.cell.spent(),
        stop_reason: run.stop_reason(interrupted),
        predicted_sigma_mm: run.estimate.map(|e| e.sigma_mm),
    })
}

/// Startup: both streams must speak before the log is created and the first pose is
/// commanded. Returns the events seen meanwhile, or `None` if `shutdown` came first.
/// `names` are the EGM socket's and the indicator's, for the error.
async fn wait_for_devices(
    setup: &RunSetup,
    rx: &mut mpsc::UnboundedReceiver<Event>,
    names: (String, String),
    shutdown: &mut (impl Future<Output = ()> + Unpin),
) -> Result<Option<Vec<Event>>, RunError> {
    let (egm_name, indicator_name) = names;
    let deadline = tokio::time::Instant::now() + setup.startup_timeout;
    let mut last_fault = String::from("none");
    let (mut egm, mut readings) = (0u64, 0u64);
    let mut early = Vec::new();
    while egm == 0 || readings == 0 {
        let ev = tokio::select! {
            _ = &mut *shutdown => return Ok(None),
            ev = tokio::time::timeout_at(deadline, rx.recv()) => ev,
        };
        let ev = match ev {
            Ok(Some(ev)) => ev,
            Ok(None) => return Err(RunError::Device("device tasks ended".into())),
            Err(_) if egm == 0 => {
                return Err(RunError::Device(format!(
                    "no EGM message from the controller on {egm_name} within {:?}",
                    setup.startup_timeout
                )));
            }
            Err(_) => {
                return Err(RunError::Device(format!(
                    "the indicator on {indicator_name} gave no reading within {:?} (last fault: {last_fault})",
                    setup.startup_timeout
                )));
            }
        };
        match &ev {
            Event::Egm(_) => egm += 1,
            Event::Reading(_) => readings += 1,
            Event::Fault { fault, .. } => last_fault = fault.to_string(),
            Event::Step(_) => {}
        }
        early.push(ev);
    }
    Ok(Some(early))
}

/// What the once-a-second report compares against.
struct Report {
    last: Instant,
    seen: (u64, u64),
}

/// The loop's 50 ms tick: hand the log over, retry or give up the pose, report once a
/// second, split the file when due.
fn on_tick(
    run: &mut Run<'_>,
    report: &mut Report,
    obs: &mut dyn RunObserver,
) -> Result<(), RunError> {
    run.rec.hand_over()?;
    if run.retry_at.is_some_and(|t| Instant::now() >= t) {
        run.command();
    }
    if run.pose_started.elapsed() > run.setup.pose_timeout {
        run.give_up("pose_timeout_s passed")?;
    }
    if report.last.elapsed() >= Duration::from_secs(1) {
        report.last = Instant::now();
        run.diagnostics()?;
        run.poll_estimate();
        let p = run.progress();
        run.log(Topic::Progress, Stamp::now(), &p)?;
        obs.progress(&p);
        if run.events_seen.0 > report.seen.0 && run.events_seen.1 > report.seen.1 {
            obs.alive();
        }
        report.seen = run.events_seen;
    }
    if run.rec.should_split() {
        run.split()?;
    }
    Ok(())
}

/// The event loop proper; returns whether it was interrupted.
async fn drive(
    run: &mut Run<'_>,
    rx: &mut mpsc::UnboundedReceiver<Event>,
    shutdown: &mut (impl Future<Output = ()> + Unpin),
    obs: &mut dyn RunObserver,
) -> Result<bool, RunError> {
    run.rec.hand_over()?;
    obs.ready(run.rec.target());
    run.started = Instant::now();
    run.pose_started = Instant::now();
    if run.pose < run.setup.poses.len() {
        run.command();
    }
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    let mut report = Report {
        last: Instant::now(),
        seen: run.events_seen,
    };
    let mut stopping: Option<Instant> = None;
    while run.pose < run.setup.poses.len() && run.stopped.is_none() {
        tokio::select! {
            _ = &mut *shutdown, if stopping.is_none() => {
                tracing::info!("stop requested; finishing the current pose");
                obs.stopping();
                stopping = Some(Instant::now());
            }
            ev = rx.recv() => match ev {
                Some(ev) => run.on_event(ev)?,
                None => return Err(RunError::Device("device tasks ended".into())),
            },
            _ = tick.tick() => on_tick(run, &mut report, obs)?,
        }
        let before = run.pose;
        // Everything the devices told before `now` is handed over before the window is
        // judged at `now`: a loop running late (a loaded machine) would otherwise judge a
        // window overdue while its streams' reports wait in the queue, and measure it again.
        let now = Stamp::now().mono_ns;
        while let Ok(ev) = rx.try_recv() {
            run.on_event(ev)?;
        }
        if let Some(o) = run.measurer.poll(now) {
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

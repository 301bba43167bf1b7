//! The run loop's state and what it does with each event: log it, feed the window logic,
//! follow the pose stepper, store points and give poses up.

use super::view::View;
use super::{RunObserver, RunSetup};
use crate::acquire::cell_time::CellTimer;
use crate::acquire::clock::ClockSync;
use crate::acquire::online::{Estimate, Estimator, Measured, reached, refit_due, time_to_target};
use crate::acquire::streams::{Counters, Event, StepEvent};
use abb_egm::{Received, SeqEvent};
use cablecal_log::foxglove::{Log as FoxgloveLog, LogLevel};
use cablecal_log::measure::{Disturbance, EgmSample, LengthSample, Measurer, Outcome};
use cablecal_log::recorder::{RecordError, split_path};
use cablecal_log::records::{
    ClockMsg, DiagnosticsMsg, DisturbanceMsg, EgmCounts, EgmMsg, FaultMsg, IndicatorCounts,
    LengthMsg, PointMsg, ProgressMsg, RunMsg, RwsCounts, StepEvent as Logged, StepMsg, Topic,
};
use cablecal_log::writer::LogWriter;
use drawstring::Stamp;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// The loop's own state.
pub(super) struct Run<'a> {
    pub(super) setup: &'a RunSetup,
    pub(super) rec: LogWriter,
    pub(super) file_index: u32,
    pub(super) measurer: Measurer,
    pub(super) clock: ClockSync,
    pub(super) counters: Arc<Counters>,
    pub(super) commands: mpsc::UnboundedSender<(usize, Vec<f64>)>,
    pub(super) pose: usize,
    pub(super) attempt: u32,
    pub(super) pose_started: Instant,
    pub(super) retry_at: Option<Instant>,
    pub(super) points: usize,
    pub(super) poses_failed: usize,
    pub(super) remeasured: u64,
    pub(super) started: Instant,
    pub(super) events_seen: (u64, u64),
    pub(super) readings: u64,
    pub(super) view: View,
    /// The robot time the run has cost.
    pub(super) cell: CellTimer,
    /// The online calibration's thread, its points (joints in degrees, length), the point
    /// count of its last refit and its latest answer.
    pub(super) online: Option<Estimator>,
    pub(super) measured: Measured,
    pub(super) last_refit: usize,
    pub(super) estimate: Option<Estimate>,
    /// Why the run stops before its plan is done (a stop rule was met).
    pub(super) stopped: Option<String>,
}

/// The `/run` message at the head of file `file_index`, whose first pose is `first_pose`.
pub(super) fn run_msg(setup: &RunSetup, file_index: u32, first_pose: usize) -> RunMsg {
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
        tares: Some(setup.tares),
        pose_groups: setup.groups.clone(),
    }
}

/// The arm's `n` axes of an EGM sample (its robot axes, then as many external ones as the
/// robot file has further joints), or all it carries when `n` is 0 or more than that (the
/// window logic then refuses the sample for its count).
fn arm_axes(s: &abb_egm::RobotSample, n: usize) -> Vec<f64> {
    match n {
        0 => s.all_axes(),
        n => s.axes(n).unwrap_or_else(|| s.all_axes()),
    }
}

impl Run<'_> {
    pub(super) fn run_msg(&self) -> RunMsg {
        run_msg(self.setup, self.file_index, self.pose)
    }

    pub(super) fn command(&mut self) {
        // A pose has the robot file's joints; the stepper writes them all.
        let q = self.setup.poses[self.pose].clone();
        let _ = self.commands.send((self.pose, q));
        self.retry_at = None;
    }

    pub(super) fn total(&self) -> usize {
        self.setup.poses.len() - self.setup.first_pose
    }

    pub(super) fn progress(&self) -> ProgressMsg {
        let done = self.points + self.poses_failed;
        let secs = self.started.elapsed().as_secs_f64();
        let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
        let left = self.total().saturating_sub(done);
        let cell_time_s = self.cell.spent().total_s;
        ProgressMsg {
            done: self.points,
            total: self.total(),
            rate_per_s: rate,
            eta_s: (rate > 0.0).then(|| left as f64 / rate),
            cell_time_s,
            predicted_sigma_mm: self.estimate.map(|e| e.sigma_mm),
            sigma_target_mm: self.setup.stop.until_sigma_mm,
            time_to_target_s: self
                .estimate
                .zip(self.setup.stop.until_sigma_mm)
                .map(|(e, t)| time_to_target(&e, t, self.points, cell_time_s)),
        }
    }

    pub(super) fn log<T: serde::Serialize>(
        &mut self,
        topic: Topic,
        at: Stamp,
        msg: &T,
    ) -> Result<(), RecordError> {
        self.rec.write(topic, at.wall_ns, at.wall_ns, msg)
    }

    pub(super) fn step_msg(
        &mut self,
        pose: usize,
        command: u64,
        event: Logged,
        at: Stamp,
        message: Option<String>,
    ) -> Result<(), RecordError> {
        let msg = StepMsg {
            pose_index: pose,
            command,
            event,
            target_deg: self.setup.poses[pose].clone(),
            t_mono_ns: at.mono_ns,
            message,
        };
        self.log(Topic::Step, at, &msg)
    }

    /// The current pose is finished (stored or given up): on to the next, unless a stop
    /// rule is met.
    pub(super) fn next_pose(&mut self) {
        self.pose += 1;
        self.attempt = 0;
        self.pose_started = Instant::now();
        self.check_stop_rules();
        if self.pose < self.setup.poses.len() && self.stopped.is_none() {
            self.command();
        }
    }

    /// A stored point for the online calibration; a refit is handed over when due.
    fn learn(&mut self, joints_deg: &[f64], length: f64) {
        let Some(online) = &mut self.online else {
            return;
        };
        self.measured.push((joints_deg.to_vec(), length));
        if refit_due(self.measured.len(), self.last_refit) && online.submit(self.measured.clone()) {
            self.last_refit = self.measured.len();
        }
    }

    /// Takes the online calibration's latest answer, if one came.
    pub(super) fn poll_estimate(&mut self) {
        if let Some(e) = self.online.as_mut().and_then(Estimator::poll) {
            tracing::debug!(
                points = e.points,
                sigma_mm = e.sigma_mm,
                "online calibration"
            );
            self.estimate = Some(e);
        }
    }

    /// Sets why the run stops if the sigma target or the robot-time bound is met.
    fn check_stop_rules(&mut self) {
        self.poll_estimate();
        let rules = &self.setup.stop;
        let spent = self.cell.spent().total_s;
        if let (Some(target), Some(e)) = (rules.until_sigma_mm, self.estimate)
            && reached(&e, target)
        {
            self.stopped = Some(format!(
                "the predicted position sigma {:.4} mm reached the target {target} mm after {} points",
                e.sigma_mm, e.points
            ));
        } else if let Some(max) = rules.max_cell_s
            && spent >= max
        {
            self.stopped = Some(format!(
                "the robot time {:.1} min reached the bound of {:.1} min",
                spent / 60.0,
                max / 60.0
            ));
        }
    }

    /// Why the run ended (`interrupted`: by a stop request).
    pub(super) fn stop_reason(&self, interrupted: bool) -> String {
        match (&self.stopped, interrupted) {
            (Some(why), _) => why.clone(),
            (None, true) => "a stop was requested".into(),
            (None, false) if self.pose >= self.setup.poses.len() => "the plan is done".into(),
            (None, false) => "the run ended early".into(),
        }
    }

    pub(super) fn give_up(&mut self, why: &str) -> Result<(), RecordError> {
        tracing::warn!(pose = self.pose, reason = why, "pose given up");
        self.foxglove_log(
            LogLevel::Error,
            format!("pose {} given up: {why}", self.pose),
        )?;
        self.step_msg(
            self.pose,
            0,
            Logged::GivenUp,
            Stamp::now(),
            Some(why.into()),
        )?;
        self.poses_failed += 1;
        self.cell.given_up(Stamp::now().mono_ns);
        self.measurer.cancel();
        self.next_pose();
        Ok(())
    }

    pub(super) fn on_event(&mut self, ev: Event) -> Result<(), RecordError> {
        match ev {
            Event::Egm(r) => self.on_egm(r)?,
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
                    drawstring::Fault::Decode => "decode",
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
                let text = format!("indicator fault ({kind}): {}", msg.message);
                self.foxglove_log(LogLevel::Warning, text)?;
                self.measurer
                    .push_fault(from.mono_ns, to.mono_ns, kind.into());
            }
            Event::Step(step) => self.on_step(step)?,
        }
        Ok(())
    }

    /// An EGM message: logged, shown on the Foxglove channels, fed to the clock estimate
    /// and the window logic.
    fn on_egm(&mut self, r: Received) -> Result<(), RecordError> {
        self.events_seen.0 += 1;
        let s = &r.sample;
        let msg = EgmMsg {
            seq: s.seqno,
            tm_ms: s.tm_ms,
            t_mono_ns: r.received.mono_ns,
            robot_time_s: s.robot_time_s,
            joints_deg: arm_axes(s, self.setup.window.joints),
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
        self.foxglove_pose(r.received.wall_ns, publish, &msg.joints_deg)?;
        self.cell.egm(r.received.mono_ns, s.tm_ms);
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
        Ok(())
    }

    pub(super) fn on_step(&mut self, step: StepEvent) -> Result<(), RecordError> {
        match step {
            StepEvent::Commanded { pose, command, at } => {
                self.step_msg(pose, command, Logged::Commanded, at, None)?;
                if pose == self.pose {
                    self.cell.commanded(at.mono_ns);
                }
            }
            StepEvent::Done { pose, command, at } => {
                self.step_msg(pose, command, Logged::Done, at, None)?;
                if pose == self.pose {
                    self.cell.done(at.mono_ns);
                    self.measurer.set_target(&self.setup.poses[pose]);
                    self.measurer.begin(at.mono_ns);
                }
            }
            StepEvent::Timeout { pose, command, at } => {
                self.step_msg(pose, command, Logged::Timeout, at, None)?;
                if pose == self.pose {
                    self.retry_at = Some(Instant::now());
                }
            }
            StepEvent::Failed { pose, at, message } => {
                tracing::warn!(pose, error = %message, "pose command failed; retrying");
                self.foxglove_log(
                    LogLevel::Warning,
                    format!("pose {pose}: the command failed ({message}); retrying"),
                )?;
                self.step_msg(pose, 0, Logged::Failed, at, Some(message))?;
                if pose == self.pose {
                    self.retry_at = Some(Instant::now() + Duration::from_millis(200));
                }
            }
        }
        Ok(())
    }

    pub(super) fn on_outcome(
        &mut self,
        o: Outcome,
        obs: &mut dyn RunObserver,
    ) -> Result<(), RecordError> {
        let now = Stamp::now();
        if let Some((start, _)) = self.measurer.last_window() {
            self.cell.window(start);
        }
        match o {
            Outcome::Point(measured) => self.on_point(measured, now, obs),
            Outcome::Disturbed(reason) => self.on_disturbed(reason, now),
        }
    }

    /// Logs a measured point and moves on to the next pose.
    fn on_point(
        &mut self,
        measured: cablecal_log::measure::Measured,
        now: Stamp,
        obs: &mut dyn RunObserver,
    ) -> Result<(), RecordError> {
        self.cell
            .point(measured.start_mono_ns, measured.end_mono_ns);
        let msg = PointMsg {
            index: self.points,
            pose_index: self.pose,
            session: self.setup.session.clone(),
            attempt: self.attempt,
            group: self.setup.groups.get(self.pose).copied(),
            cell_time_s: Some(self.cell.spent().total_s),
            measured,
        };
        self.log(Topic::Point, now, &msg)?;
        self.points += 1;
        self.learn(&msg.measured.joints_deg, msg.measured.length);
        obs.point(&msg, now.wall_ns, &self.progress());
        self.next_pose();
        Ok(())
    }

    /// Logs a disturbed window and measures again; off the commanded target, commands
    /// the pose again first.
    fn on_disturbed(&mut self, reason: Disturbance, now: Stamp) -> Result<(), RecordError> {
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
        if let Disturbance::OffTarget {
            joint,
            deviation_deg,
        } = reason
        {
            // Not the commanded pose (a command reported done unexecuted): the window is
            // never stored; command the pose again.
            tracing::warn!(
                pose = self.pose,
                joint,
                deviation_deg,
                "robot is not at the commanded target; commanding it again"
            );
            self.foxglove_log(
                LogLevel::Warning,
                format!(
                    "pose {}: joint {joint} is {deviation_deg:.3} deg off the commanded target; commanding it again",
                    self.pose
                ),
            )?;
            self.measurer.cancel();
            self.command();
        }
        Ok(())
    }

    pub(super) fn diagnostics(&mut self) -> Result<(), RecordError> {
        let egm = self.counters.egm.lock().map(|c| *c).unwrap_or_default();
        let ind = self
            .counters
            .indicator
            .lock()
            .map(|c| *c)
            .unwrap_or_default();
        let rws = self.counters.rws.lock().map(|c| *c).unwrap_or_default();
        let msg = DiagnosticsMsg {
            egm: EgmCounts {
                received: egm.seq.received,
                lost: egm.seq.lost,
                gaps: egm.seq.gaps,
                resets: egm.seq.resets,
                stale: egm.stale,
                wrong_source: egm.wrong_source,
                malformed: egm.malformed,
                oversized: egm.oversized,
                unconfirmed: egm.unconfirmed,
            },
            indicator: IndicatorCounts {
                timeouts: ind.timeouts,
                bad_crc: ind.bad_crc,
                exceptions: ind.exceptions,
                invalid_status: ind.invalid_status,
                port_lost: ind.port_lost,
                decode: ind.decode,
                reopens: ind.reopens,
                garbage_events: ind.garbage_events,
                garbage_bytes: ind.garbage_bytes,
                resyncs: ind.resyncs,
            },
            rws: RwsCounts {
                requests: rws.requests,
                handshakes: rws.handshakes,
                reauthentications: rws.reauthentications,
                busy_backoffs: rws.busy_backoffs,
            },
            points: self.points,
            remeasured: self.remeasured,
            poses_failed: self.poses_failed,
            cell_time: Some(self.cell.spent()),
            stop_reason: self.stopped.clone(),
            predicted_sigma_mm: self.estimate.map(|e| e.sigma_mm),
        };
        self.log(Topic::Diagnostics, Stamp::now(), &msg)?;
        if let Some(c) = self.clock.estimate() {
            let msg = ClockMsg {
                offset_ms: c.offset_ms,
                drift_ppm: c.drift_ppm,
                samples: c.samples,
                buckets: c.buckets,
            };
            self.log(Topic::Clock, Stamp::now(), &msg)?;
        }
        Ok(())
    }

    /// Continues in the next file of the run (the writer finishes the current one).
    pub(super) fn split(&mut self) -> Result<(), RecordError> {
        self.diagnostics()?;
        self.file_index += 1;
        let next = split_path(&self.setup.output, self.file_index);
        self.rec.split(&next, &self.run_msg())?;
        self.foxglove_head()
    }

    /// What every file starts with for Foxglove: the robot and the plan.
    pub(super) fn foxglove_head(&mut self) -> Result<(), RecordError> {
        let now = Stamp::now();
        self.log(Topic::RobotDescription, now, &self.view.description())?;
        let plan = self.view.plan(now.wall_ns, &self.setup.poses);
        self.log(Topic::Scene, now, &plan)
    }

    /// A warning or error of the run on `/log`, as Foxglove's Log panel shows it.
    pub(super) fn foxglove_log(
        &mut self,
        level: LogLevel,
        message: String,
    ) -> Result<(), RecordError> {
        let now = Stamp::now();
        self.log(
            Topic::Log,
            now,
            &FoxgloveLog::new(now.wall_ns, level, message),
        )
    }

    /// The robot at `joints_deg` on the moving Foxglove channels, when they are due.
    fn foxglove_pose(
        &mut self,
        wall_ns: u64,
        publish_ns: u64,
        joints_deg: &[f64],
    ) -> Result<(), RecordError> {
        if !self.view.due(publish_ns) {
            return Ok(());
        }
        let js = self.view.joint_states(publish_ns, joints_deg);
        self.rec
            .write(Topic::JointStates, wall_ns, publish_ns, &js)?;
        let tf = self.view.frames(publish_ns, joints_deg);
        self.rec.write(Topic::Tf, wall_ns, publish_ns, &tf)?;
        let cable = self.view.cable(publish_ns, joints_deg);
        self.rec.write(Topic::Scene, wall_ns, publish_ns, &cable)
    }
}

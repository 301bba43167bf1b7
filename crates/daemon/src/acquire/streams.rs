//! The daemon's I/O tasks, each a thin loop around a driver that turns what it sees into
//! timestamped events on one channel: the EGM receiver, the indicator poller and the
//! pose stepper over RWS. All decisions are taken by the run loop.

use abb_egm::{EgmReceiver, Received, RecvStats};
use abb_rws::client::{RwsClient, RwsCounts, STEP_MODULE};
use drawstring::{Fault, FaultCounts, Indicator, Reading, Stamp};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// One thing that happened at the cell.
#[derive(Debug)]
pub enum Event {
    Egm(Received),
    Reading(Reading),
    /// A failed poll: request sent at `from`, failure known at `to`.
    Fault {
        from: Stamp,
        to: Stamp,
        fault: Fault,
    },
    Step(StepEvent),
}

/// What the pose stepper reports.
#[derive(Debug, Clone, PartialEq)]
pub enum StepEvent {
    Commanded {
        pose: usize,
        command: u64,
        at: Stamp,
    },
    Done {
        pose: usize,
        command: u64,
        at: Stamp,
    },
    Timeout {
        pose: usize,
        command: u64,
        at: Stamp,
    },
    Failed {
        pose: usize,
        at: Stamp,
        message: String,
    },
}

/// Counters the tasks share with the run loop (for diagnostics).
#[derive(Debug, Default)]
pub struct Counters {
    pub egm: Mutex<RecvStats>,
    pub indicator: Mutex<FaultCounts>,
    pub rws: Mutex<RwsCounts>,
}

/// Receives the EGM stream until the channel closes.
pub fn spawn_egm(
    mut rx: EgmReceiver,
    tx: mpsc::UnboundedSender<Event>,
    counters: Arc<Counters>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        loop {
            match rx.recv().await {
                Ok(r) => {
                    if let Ok(mut c) = counters.egm.lock() {
                        *c = rx.stats();
                    }
                    if tx.send(Event::Egm(r)).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    tracing::warn!(error = %e, "EGM socket error");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    })
}

/// Polls the indicator at its configured rate until the channel closes. A lost port is
/// retried by the driver (with back-off); every failure is an event.
pub fn spawn_indicator(
    mut ind: Indicator,
    tx: mpsc::UnboundedSender<Event>,
    counters: Arc<Counters>,
) -> tokio::task::JoinHandle<()> {
    let period = Duration::from_secs_f64(1.0 / ind.config().poll_hz);
    tokio::spawn(async move {
        let mut next = tokio::time::Instant::now();
        loop {
            let from = Stamp::now();
            let event = match ind.read().await {
                Ok(r) => Event::Reading(r),
                Err(fault) => Event::Fault {
                    from,
                    to: Stamp::now(),
                    fault,
                },
            };
            if let Ok(mut c) = counters.indicator.lock() {
                *c = ind.faults();
            }
            if tx.send(event).is_err() {
                return;
            }
            next += period;
            let now = tokio::time::Instant::now();
            if next < now {
                next = now;
            } else {
                tokio::time::sleep_until(next).await;
            }
        }
    })
}

/// Executes pose commands (`config/rapid/CalibStep.mod`): for each (pose, target) it
/// writes the target, increments the command counter and polls `done`, reporting each
/// stage. It stops when the command channel closes, and logs out.
pub fn spawn_stepper(
    mut rws: RwsClient,
    mut commands: mpsc::UnboundedReceiver<(usize, Vec<f64>)>,
    tx: mpsc::UnboundedSender<Event>,
    move_timeout: Duration,
    counters: Arc<Counters>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        // The controller's command counter, read again after any failure (a write that
        // failed may or may not have landed).
        let mut known: Option<u64> = None;
        // Consecutive commands whose credentials were refused: each waits longer, so a
        // wrong password does not become hundreds of logins a minute.
        let mut refusals = 0u32;
        while let Some((pose, target)) = commands.recv().await {
            if refusals > 0 {
                let wait = refusal_wait(refusals);
                tracing::warn!(
                    ?wait,
                    "RWS refused the credentials; waiting before the next login"
                );
                tokio::time::sleep(wait).await;
            }
            let refused_before = rws.counts().refused;
            let event = step(&mut rws, &mut known, pose, &target, move_timeout, &tx).await;
            refusals = if rws.counts().refused > refused_before {
                refusals + 1
            } else {
                0
            };
            if let Ok(mut c) = counters.rws.lock() {
                *c = rws.counts();
            }
            if tx.send(Event::Step(event)).is_err() {
                break;
            }
        }
        if let Err(e) = rws.logout().await {
            tracing::warn!(error = %e, "RWS logout failed");
        }
    })
}

/// How long to wait before the next login after `refusals` consecutive refused ones:
/// doubling from one second, at most thirty.
pub fn refusal_wait(refusals: u32) -> Duration {
    if refusals == 0 {
        return Duration::ZERO;
    }
    (Duration::from_millis(500) * 2u32.pow(refusals.min(6))).min(Duration::from_secs(30))
}

/// The controller's step counter did not read as a number.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BadCounter(String);

impl From<String> for BadCounter {
    fn from(message: String) -> Self {
        BadCounter(message)
    }
}

fn counter(s: &str) -> Result<u64, BadCounter> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v >= 0.0)
        .map(|v| v as u64)
        .ok_or_else(|| BadCounter(format!("{STEP_MODULE} counter is not a number: {s:?}")))
}

async fn step(
    rws: &mut RwsClient,
    known: &mut Option<u64>,
    pose: usize,
    target: &[f64],
    timeout: Duration,
    tx: &mpsc::UnboundedSender<Event>,
) -> StepEvent {
    let event = step_once(rws, *known, pose, target, timeout, tx).await;
    *known = match &event {
        StepEvent::Done { command, .. } | StepEvent::Timeout { command, .. } => Some(*command),
        StepEvent::Failed { .. } | StepEvent::Commanded { .. } => None,
    };
    event
}

async fn step_once(
    rws: &mut RwsClient,
    known: Option<u64>,
    pose: usize,
    target: &[f64],
    timeout: Duration,
    tx: &mpsc::UnboundedSender<Event>,
) -> StepEvent {
    let failed = |message: String| StepEvent::Failed {
        pose,
        at: Stamp::now(),
        message,
    };
    let current = match known {
        Some(c) => c,
        None => match read_counter(rws, "command").await {
            Ok(c) => c,
            Err(e) => return failed(e),
        },
    };
    let command = current + 1;
    let literal = match abb_rws::resource::jointtarget_literal(target) {
        Ok(l) => l,
        Err(e) => return failed(e.to_string()),
    };
    if let Err(e) = rws.write_symbol(STEP_MODULE, "target", &literal).await {
        return failed(e.to_string());
    }
    if let Err(e) = rws
        .write_symbol(STEP_MODULE, "command", &command.to_string())
        .await
    {
        return failed(e.to_string());
    }
    let _ = tx.send(Event::Step(StepEvent::Commanded {
        pose,
        command,
        at: Stamp::now(),
    }));
    wait_done(rws, pose, command, timeout).await
}

/// The step module's counter `name`, or what went wrong reading it.
async fn read_counter(rws: &mut RwsClient, name: &str) -> Result<u64, String> {
    let s = rws
        .read_symbol(STEP_MODULE, name)
        .await
        .map_err(|e| e.to_string())?;
    counter(&s).map_err(|e| e.to_string())
}

/// Polls the step module's `done` until it reaches `command` or `timeout` passes.
async fn wait_done(rws: &mut RwsClient, pose: usize, command: u64, timeout: Duration) -> StepEvent {
    let deadline = Instant::now() + timeout;
    loop {
        // The client paces requests itself; this only keeps a zero pace from spinning.
        tokio::time::sleep(Duration::from_millis(1)).await;
        match read_counter(rws, "done").await {
            Ok(d) if d == command => {
                return StepEvent::Done {
                    pose,
                    command,
                    at: Stamp::now(),
                };
            }
            Ok(_) => {}
            Err(message) => {
                return StepEvent::Failed {
                    pose,
                    at: Stamp::now(),
                    message,
                };
            }
        }
        if Instant::now() >= deadline {
            return StepEvent::Timeout {
                pose,
                command,
                at: Stamp::now(),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_refusals_back_off_to_thirty_seconds() {
        let waits: Vec<u64> = (0..8).map(|n| refusal_wait(n).as_millis() as u64).collect();
        assert_eq!(waits, [0, 1000, 2000, 4000, 8000, 16000, 30000, 30000]);
    }
}

//! How a run shows itself: a progress bar on a terminal, JSON lines on standard output
//! otherwise (one per stored point and one per second of progress, for other tools), and
//! systemd's readiness, status, watchdog and stopping notifications when run by systemd.

use super::run::RunObserver;
use cablecal_log::records::{PointMsg, ProgressMsg};
use drawstring::reading::rfc3339;
use sd_notify::NotifyState;
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// The terminal / journal / systemd observer.
#[derive(Debug)]
pub struct Console {
    bar: bool,
    watchdog: bool,
    last_draw: Option<Instant>,
}

impl Console {
    /// A bar when standard error is a terminal and `progress` is on; JSON lines otherwise.
    pub fn new(progress: bool) -> Console {
        Console {
            bar: progress && std::io::stderr().is_terminal(),
            watchdog: sd_notify::watchdog_enabled().is_some(),
            last_draw: None,
        }
    }

    fn notify(&self, states: &[NotifyState]) {
        // A no-op outside systemd (no NOTIFY_SOCKET).
        let _ = sd_notify::notify(states);
    }

    fn draw(&mut self, p: &ProgressMsg, force: bool) {
        if self
            .last_draw
            .is_some_and(|t| !force && t.elapsed() < Duration::from_millis(100))
        {
            return;
        }
        self.last_draw = Some(Instant::now());
        let width = 30;
        let filled = (width * p.done.min(p.total))
            .checked_div(p.total)
            .unwrap_or(width);
        let eta = p.eta_s.map_or("--".to_string(), |s| {
            format!("{}m{:02}s", (s / 60.0) as u64, (s % 60.0) as u64)
        });
        let mut err = std::io::stderr().lock();
        let _ = write!(
            err,
            "\r[{}{}] {}/{} points  {:.1} pt/s  ETA {eta}   ",
            "#".repeat(filled),
            " ".repeat(width - filled),
            p.done,
            p.total,
            p.rate_per_s
        );
        let _ = err.flush();
    }

    fn line(&self, v: serde_json::Value) {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{v}");
        let _ = out.flush();
    }
}

fn status(p: &ProgressMsg) -> String {
    format!(
        "{}/{} points, {:.1} points/s",
        p.done, p.total, p.rate_per_s
    )
}

impl RunObserver for Console {
    fn ready(&mut self, file: &Path) {
        tracing::info!(file = %file.display(), "devices answering; recording");
        self.notify(&[
            NotifyState::Ready,
            NotifyState::Status(&format!("recording to {}", file.display())),
        ]);
    }

    fn point(&mut self, point: &PointMsg, wall_ns: u64, p: &ProgressMsg) {
        if self.bar {
            self.draw(p, p.done == p.total);
        } else {
            self.line(serde_json::json!({
                "event": "point",
                "index": point.index,
                "pose_index": point.pose_index,
                "t_wall": rfc3339(wall_ns),
                "t_wall_ns": wall_ns,
                "length": point.measured.length,
                "done": p.done,
                "total": p.total,
            }));
        }
    }

    fn progress(&mut self, p: &ProgressMsg) {
        if self.bar {
            self.draw(p, true);
        } else {
            self.line(serde_json::json!({
                "event": "progress",
                "done": p.done,
                "total": p.total,
                "rate_per_s": p.rate_per_s,
                "eta_s": p.eta_s,
            }));
        }
        self.notify(&[NotifyState::Status(&status(p))]);
    }

    fn alive(&mut self) {
        if self.watchdog {
            self.notify(&[NotifyState::Watchdog]);
        }
    }

    fn stopping(&mut self) {
        self.notify(&[NotifyState::Stopping]);
    }

    fn file_finished(&mut self, path: &Path) {
        if self.bar {
            let _ = writeln!(std::io::stderr());
        }
        tracing::info!(file = %path.display(), "log finished");
    }
}

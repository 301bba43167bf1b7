//! How a run shows itself: a progress bar on a terminal, JSON lines on standard output
//! otherwise (one per stored point and one per second of progress, for other tools), and
//! systemd's readiness, status, watchdog and stopping notifications when run by systemd.

use super::run::RunObserver;
use cablecal_log::records::{PointMsg, ProgressMsg};
use drawstring::reading::rfc3339;
use indicatif::{ProgressBar, ProgressStyle};
use sd_notify::NotifyState;
use std::io::{IsTerminal, Write};
use std::path::Path;

/// The terminal / journal / systemd observer.
#[derive(Debug)]
pub struct Console {
    /// The bar on a terminal (indicatif draws it on standard error, at most 20 times a
    /// second); `None`: JSON lines on standard output.
    bar: Option<ProgressBar>,
    watchdog: bool,
}

impl Console {
    /// A bar when standard error is a terminal and `progress` is on; JSON lines otherwise.
    pub fn new(progress: bool) -> Console {
        let bar = (progress && std::io::stderr().is_terminal()).then(|| {
            let style = ProgressStyle::with_template("[{bar:30}] {pos}/{len} points  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("#>-");
            ProgressBar::new(0).with_style(style)
        });
        Console {
            bar,
            watchdog: sd_notify::watchdog_enabled().is_some(),
        }
    }

    fn notify(&self, states: &[NotifyState]) {
        // A no-op outside systemd (no NOTIFY_SOCKET).
        let _ = sd_notify::notify(states);
    }

    /// Points done, rate and time left, as the run estimates them (its rate knows the
    /// plan's moves, which a bar's own guess would not).
    fn draw(bar: &ProgressBar, p: &ProgressMsg) {
        bar.set_length(p.total as u64);
        bar.set_position(p.done.min(p.total) as u64);
        let eta = p.eta_s.map_or("--".to_string(), minutes);
        bar.set_message(format!(
            "{:.1} pt/s  robot time {}{}  ETA {eta}",
            p.rate_per_s,
            minutes(p.cell_time_s),
            sigma_text(p)
        ));
    }

    fn line(&self, v: serde_json::Value) {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{v}");
        let _ = out.flush();
    }
}

/// The online calibration's sigma, with the target and the robot time to it when one is
/// set: `  sigma 0.0031 mm (target 0.0012, 24m10s more)`.
fn sigma_text(p: &ProgressMsg) -> String {
    let Some(s) = p.predicted_sigma_mm else {
        return String::new();
    };
    match (p.sigma_target_mm, p.time_to_target_s) {
        (Some(t), Some(left)) => format!("  sigma {s:.4} mm (target {t}, {} more)", minutes(left)),
        _ => format!("  sigma {s:.4} mm"),
    }
}

/// Seconds as `12m05s` (hours as `3h12m`).
pub fn minutes(s: f64) -> String {
    let s = s.max(0.0);
    if s >= 3600.0 {
        format!(
            "{}h{:02}m",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    } else {
        format!("{}m{:02}s", (s / 60.0) as u64, (s % 60.0) as u64)
    }
}

fn status(p: &ProgressMsg) -> String {
    format!(
        "{}/{} points, {:.1} points/s, robot time {}{}",
        p.done,
        p.total,
        p.rate_per_s,
        minutes(p.cell_time_s),
        sigma_text(p)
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
        if let Some(bar) = &self.bar {
            Self::draw(bar, p);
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
        if let Some(bar) = &self.bar {
            Self::draw(bar, p);
        } else {
            self.line(serde_json::json!({
                "event": "progress",
                "done": p.done,
                "total": p.total,
                "rate_per_s": p.rate_per_s,
                "eta_s": p.eta_s,
                "cell_time_s": p.cell_time_s,
                "predicted_sigma_mm": p.predicted_sigma_mm,
                "time_to_target_s": p.time_to_target_s,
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
        if let Some(bar) = &self.bar {
            bar.finish();
        }
        tracing::info!(file = %path.display(), "log finished");
    }
}

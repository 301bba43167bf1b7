//! The robot time a run costs, on the controller's clock: what a user of the cell feels
//! while it calibrates instead of producing. The controller's cycle clock (EGM's `tm`,
//! milliseconds) is followed from the EGM stream and mapped onto the host's monotonic
//! clock, so that every event the run sees on the host (a command, RAPID's `done`, a window)
//! is placed on the controller's time line. A simulated controller runs its clock at its
//! simulated pace, so a simulated run reports what a real cell would spend.
//!
//! Each stretch of time between the first command and the last point goes to exactly one
//! part (moving, settling, measuring, re-measuring), so the parts add up to the total.

use cablecal_log::records::CellTimeMsg;

/// Host time over which a controller clock that has not advanced is taken to be absent.
const STUCK_AFTER_NS: u64 = 1_000_000_000;

/// Host time the clock's rate is first measured over (a few EGM cycles).
const RATE_AFTER_NS: u64 = 20_000_000;

/// A backward step of `tm` larger than this is a controller restart, not a late datagram.
const RESTART_MS: u32 = 1_000;

/// The controller's clock as seen from the host: (host monotonic ns, controller ms) at the
/// first and the latest EGM message, `tm` unwrapped past its 32-bit range.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ControllerClock {
    first: Option<(u64, f64)>,
    latest: Option<(u64, f64)>,
    raw: u32,
}

impl ControllerClock {
    /// One EGM message: received at `mono_ns` (host), stamped `tm_ms` by the controller.
    /// A datagram older than the latest is ignored; a restart of the controller's clock
    /// continues the time line where it was.
    pub fn push(&mut self, mono_ns: u64, tm_ms: u32) {
        let Some((_, ms)) = self.latest else {
            self.first = Some((mono_ns, f64::from(tm_ms)));
            self.latest = self.first;
            self.raw = tm_ms;
            return;
        };
        let ahead = tm_ms.wrapping_sub(self.raw);
        let behind = self.raw.wrapping_sub(tm_ms);
        if ahead <= u32::MAX / 2 {
            self.latest = Some((mono_ns, ms + f64::from(ahead)));
        } else if behind > RESTART_MS {
            let now = self.host_ms(mono_ns);
            self.latest = Some((mono_ns, now));
        } else {
            return;
        }
        self.raw = tm_ms;
    }

    /// Controller milliseconds per host nanosecond, from the first to the latest message;
    /// `None` while the clock has not yet been followed for a few cycles, or has not
    /// advanced.
    fn rate(&self) -> Option<f64> {
        let ((m0, c0), (m1, c1)) = (self.first?, self.latest?);
        let span = m1.checked_sub(m0)?;
        (span >= RATE_AFTER_NS && c1 > c0).then(|| (c1 - c0) / span as f64)
    }

    /// Whether the controller's clock is followed: it advanced, or has not been watched
    /// for long enough to tell (else host time stands in for it).
    pub fn advancing(&self) -> bool {
        let span = match (self.first, self.latest) {
            (Some((m0, _)), Some((m1, _))) => m1.saturating_sub(m0),
            _ => 0,
        };
        self.rate().is_some() || span < STUCK_AFTER_NS
    }

    /// The controller's time at host time `mono_ns`, ms: the latest message's, carried
    /// forward (or back) at the measured rate; host time where there is none yet.
    fn host_ms(&self, mono_ns: u64) -> f64 {
        let Some((m1, c1)) = self.latest else {
            return mono_ns as f64 / 1e6;
        };
        let rate = self.rate().unwrap_or(1e-6);
        c1 + (mono_ns as f64 - m1 as f64) * rate
    }

    /// The controller's time at host time `mono_ns`, s.
    pub fn at(&self, mono_ns: u64) -> f64 {
        self.host_ms(mono_ns) / 1e3
    }
}

/// The run's robot time, split by what the robot was doing (see the module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CellTimer {
    clock: ControllerClock,
    /// End of the last point's window (or the first command), controller s.
    since: Option<f64>,
    /// RAPID's `done` for the pose in hand, controller s.
    done: Option<f64>,
    /// Start of the pose's first window, controller s.
    first_window: Option<f64>,
    spent: CellTimeMsg,
}

impl CellTimer {
    /// An EGM message (see [`ControllerClock::push`]).
    pub fn egm(&mut self, mono_ns: u64, tm_ms: u32) {
        self.clock.push(mono_ns, tm_ms);
    }

    /// A pose was commanded at `mono_ns`: the first command starts the count.
    pub fn commanded(&mut self, mono_ns: u64) {
        if self.since.is_none() {
            self.since = Some(self.clock.at(mono_ns));
        }
    }

    /// RAPID reported the pose in hand done at `mono_ns`; a `done` after the first window
    /// (the pose commanded again) belongs to re-measuring.
    pub fn done(&mut self, mono_ns: u64) {
        if self.first_window.is_none() {
            self.done = Some(self.clock.at(mono_ns));
        }
    }

    /// A window of the pose in hand finished (stored or disturbed); it opened at
    /// `start_ns`.
    pub fn window(&mut self, start_ns: u64) {
        if self.first_window.is_none() {
            self.first_window = Some(self.clock.at(start_ns));
        }
    }

    /// The pose in hand became a point measured over `start_ns..end_ns`.
    pub fn point(&mut self, start_ns: u64, end_ns: u64) {
        let (start, end) = (self.clock.at(start_ns), self.clock.at(end_ns));
        let since = self.since.unwrap_or(start);
        let done = self.done.unwrap_or(since).clamp(since, start);
        let first = self.first_window.unwrap_or(start).clamp(done, start);
        self.spent.moving_s += done - since;
        self.spent.settling_s += first - done;
        self.spent.remeasuring_s += start - first;
        self.spent.measuring_s += (end - start).max(0.0);
        self.close(end.max(start));
    }

    /// The pose in hand was given up at `mono_ns`: its time was spent on no point.
    pub fn given_up(&mut self, mono_ns: u64) {
        let now = self.clock.at(mono_ns);
        let since = self.since.unwrap_or(now);
        self.spent.remeasuring_s += (now - since).max(0.0);
        self.close(now.max(since));
    }

    fn close(&mut self, at: f64) {
        self.since = Some(at);
        self.done = None;
        self.first_window = None;
    }

    /// The robot time so far.
    pub fn spent(&self) -> CellTimeMsg {
        let s = &self.spent;
        CellTimeMsg {
            total_s: s.moving_s + s.settling_s + s.measuring_s + s.remeasuring_s,
            clock: if self.clock.advancing() {
                "controller"
            } else {
                "host"
            }
            .into(),
            ..s.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// A controller clock running `scale` times faster than the host, from `tm0`.
    fn clock(scale: f64, tm0: u32) -> CellTimer {
        let mut t = CellTimer::default();
        for k in 0..1000u64 {
            let tm = tm0.wrapping_add((k as f64 * 4.0 * scale) as u32);
            t.egm(k * 4 * MS, tm);
        }
        t
    }

    #[test]
    fn the_parts_of_a_pose_add_up_on_the_controllers_clock() {
        let mut t = clock(80.0, 0);
        t.commanded(0);
        t.done(50 * MS);
        t.window(60 * MS);
        t.window(100 * MS);
        t.point(120 * MS, 125 * MS);
        let s = t.spent();
        let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(near(s.moving_s, 4.0), "{s:?}");
        assert!(near(s.settling_s, 0.8), "{s:?}");
        assert!(near(s.remeasuring_s, 4.8), "{s:?}");
        assert!(near(s.measuring_s, 0.4), "{s:?}");
        assert!(near(s.total_s, 10.0), "{s:?}");
        assert_eq!(s.clock, "controller");
        t.given_up(150 * MS);
        assert!(near(t.spent().remeasuring_s, 4.8 + 2.0));
    }

    #[test]
    fn a_wrapping_clock_runs_on_and_a_stuck_one_gives_way_to_host_time() {
        let mut t = clock(1.0, u32::MAX - 1000);
        t.commanded(0);
        t.point(3000 * MS, 3500 * MS);
        let s = t.spent();
        assert!((s.total_s - 3.5).abs() < 1e-9, "{s:?}");
        let mut stuck = clock(0.0, 7);
        stuck.commanded(0);
        stuck.point(2000 * MS, 2500 * MS);
        let s = stuck.spent();
        assert_eq!(s.clock, "host");
        assert!((s.total_s - 2.5).abs() < 1e-9, "{s:?}");
    }

    #[test]
    fn a_late_datagram_is_ignored_and_a_restart_continues_the_line() {
        let mut c = ControllerClock::default();
        c.push(0, 5000);
        c.push(2000 * MS, 7000);
        c.push(2004 * MS, 6990);
        assert!((c.at(2000 * MS) - 7.0).abs() < 1e-9);
        c.push(2008 * MS, 3);
        assert!((c.at(2008 * MS) - 7.008).abs() < 1e-6);
        c.push(2012 * MS, 7);
        assert!((c.at(2012 * MS) - 7.012).abs() < 1e-6);
    }
}

//! Host time stamps: every reading in the cell carries the host's monotonic clock (for
//! ordering and intervals) and its wall clock (for people and for other machines).

use std::time::{SystemTime, UNIX_EPOCH};

/// One instant on the host's monotonic clock and on its wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Stamp {
    /// CLOCK_MONOTONIC, nanoseconds.
    pub mono_ns: u64,
    /// Wall clock, nanoseconds since the Unix epoch.
    pub wall_ns: u64,
}

impl Stamp {
    /// Now, on both clocks.
    pub fn now() -> Stamp {
        let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
        let mono = t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64;
        let wall = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        Stamp {
            mono_ns: mono,
            wall_ns: wall,
        }
    }

    /// The midpoint of two stamps.
    pub fn midpoint(a: Stamp, b: Stamp) -> Stamp {
        Stamp {
            mono_ns: a.mono_ns + (b.mono_ns.saturating_sub(a.mono_ns)) / 2,
            wall_ns: a.wall_ns + (b.wall_ns.saturating_sub(a.wall_ns)) / 2,
        }
    }
}

/// RFC 3339 (UTC, microseconds) of a wall-clock time in ns since the Unix epoch.
pub fn rfc3339(wall_ns: u64) -> String {
    let secs = (wall_ns / 1_000_000_000) as i64;
    let micros = (wall_ns % 1_000_000_000) / 1000;
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{micros:06}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_of_known_instants() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00.000000Z");
        assert_eq!(
            rfc3339(1_765_772_400_123_456_789),
            "2025-12-15T04:20:00.123456Z"
        );
        assert_eq!(
            rfc3339(951_782_400_000_000_000),
            "2000-02-29T00:00:00.000000Z"
        );
    }

    #[test]
    fn now_moves_forward() {
        let a = Stamp::now();
        let b = Stamp::now();
        assert!(b.mono_ns >= a.mono_ns && a.mono_ns > 0 && a.wall_ns > 1_600_000_000_000_000_000);
    }
}

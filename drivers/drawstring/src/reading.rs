//! Readings with their timestamps, and the faults a poll can end in.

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
        let mono = nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
            .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
            .unwrap_or(0);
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

/// One measurement of the indicator.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    /// Index of the request this reading answers (requests sent since the driver started).
    pub seq: u64,
    /// Engineering value (e.g. mm).
    pub value: f64,
    /// The registers as received, in wire order.
    pub registers: Vec<u16>,
    /// When the request's first byte was handed to the port.
    pub sent: Stamp,
    /// When the reply's last byte was read.
    pub received: Stamp,
    /// False when the status register says the value is not valid.
    pub valid: bool,
}

impl Reading {
    /// Sample time: the midpoint of request and reply.
    pub fn sample(&self) -> Stamp {
        Stamp::midpoint(self.sent, self.received)
    }

    /// Round-trip time, ns.
    pub fn rtt_ns(&self) -> u64 {
        self.received.mono_ns.saturating_sub(self.sent.mono_ns)
    }

    /// Uncertainty of the sample time: half the round trip, ns.
    pub fn uncertainty_ns(&self) -> u64 {
        self.rtt_ns() / 2
    }
}

/// How a poll failed. Device exceptions are distinct from link errors.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Fault {
    #[error("no complete reply within the timeout")]
    Timeout,
    #[error("reply with a bad CRC")]
    BadCrc,
    #[error("device exception {0:#04x}")]
    Exception(u8),
    #[error("status register {status:#06x} marks the value invalid")]
    InvalidStatus { status: u16 },
    #[error("serial port unavailable: {0}")]
    PortLost(String),
}

/// Fault counts by kind, plus bytes that belonged to no reply.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultCounts {
    pub timeouts: u64,
    pub bad_crc: u64,
    pub exceptions: u64,
    pub invalid_status: u64,
    pub port_lost: u64,
    /// Successful reopenings of the port.
    pub reopens: u64,
    /// Polls whose reply came with bytes before it that belonged to no reply.
    pub garbage_events: u64,
    /// Bytes skipped because they belonged to no reply (noise, stale or late replies).
    pub garbage_bytes: u64,
    /// Resynchronisations (drains) after a fault.
    pub resyncs: u64,
}

impl FaultCounts {
    pub fn count(&mut self, fault: &Fault) {
        match fault {
            Fault::Timeout => self.timeouts += 1,
            Fault::BadCrc => self.bad_crc += 1,
            Fault::Exception(_) => self.exceptions += 1,
            Fault::InvalidStatus { .. } => self.invalid_status += 1,
            Fault::PortLost(_) => self.port_lost += 1,
        }
    }

    /// Failed polls of every kind.
    pub fn failed_polls(&self) -> u64 {
        self.timeouts + self.bad_crc + self.exceptions + self.invalid_status + self.port_lost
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
    fn sample_time_is_the_midpoint() {
        let r = Reading {
            seq: 0,
            value: 1.0,
            registers: vec![],
            sent: Stamp {
                mono_ns: 100,
                wall_ns: 1000,
            },
            received: Stamp {
                mono_ns: 300,
                wall_ns: 1200,
            },
            valid: true,
        };
        assert_eq!(
            r.sample(),
            Stamp {
                mono_ns: 200,
                wall_ns: 1100
            }
        );
        assert_eq!((r.rtt_ns(), r.uncertainty_ns()), (200, 100));
    }
}

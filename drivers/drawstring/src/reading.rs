//! Readings with their timestamps, and the faults a poll can end in.

pub use hostclock::{Stamp, rfc3339};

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
    /// A reply that framed and checked correctly but whose registers do not hold a value
    /// of the configured type (e.g. too few of them).
    #[error("reply registers do not decode as the configured value")]
    Decode,
}

/// Fault counts by kind, plus bytes that belonged to no reply.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultCounts {
    pub timeouts: u64,
    pub bad_crc: u64,
    pub exceptions: u64,
    pub invalid_status: u64,
    pub port_lost: u64,
    /// Replies whose registers did not decode as the configured value.
    pub decode: u64,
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
            Fault::Decode => self.decode += 1,
        }
    }

    /// Failed polls of every kind.
    pub fn failed_polls(&self) -> u64 {
        self.timeouts
            + self.bad_crc
            + self.exceptions
            + self.invalid_status
            + self.port_lost
            + self.decode
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

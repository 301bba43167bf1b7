//! Wire time on a serial line: characters, the 3.5-character inter-frame gap and the
//! theoretical limit of a polling loop (Modbus over Serial Line v1.02, section 2.5.1.1).

use crate::config::{IndicatorConfig, Parity};
use std::time::Duration;

/// Bits of one character: start, data, parity (if any) and stop bits.
pub fn char_bits(cfg: &IndicatorConfig) -> u32 {
    1 + u32::from(cfg.data_bits) + u32::from(cfg.parity != Parity::None) + u32::from(cfg.stop_bits)
}

/// Time to send `bytes` characters.
pub fn wire_time(cfg: &IndicatorConfig, bytes: usize) -> Duration {
    Duration::from_secs_f64(bytes as f64 * f64::from(char_bits(cfg)) / f64::from(cfg.baud))
}

/// The 3.5-character silence between frames; fixed at 1.75 ms above 19200 baud.
pub fn frame_gap(cfg: &IndicatorConfig) -> Duration {
    if cfg.baud > 19200 {
        Duration::from_micros(1750)
    } else {
        Duration::from_secs_f64(3.5 * f64::from(char_bits(cfg)) / f64::from(cfg.baud))
    }
}

/// Shortest cycle of one read of the configured registers: request, gap, device latency,
/// reply, gap.
pub fn min_cycle(cfg: &IndicatorConfig, registers: u16, latency: Duration) -> Duration {
    let request = 8;
    let reply = 5 + 2 * registers as usize;
    wire_time(cfg, request) + wire_time(cfg, reply) + 2 * frame_gap(cfg) + latency
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::IndicatorFile;

    #[test]
    fn two_registers_at_9600_8n1_cap_near_40_hz() {
        let cfg = IndicatorFile {
            port: Some("x".into()),
            baud: Some(9600),
            ..Default::default()
        }
        .validate()
        .unwrap();
        let hz = 1.0 / min_cycle(&cfg, 2, Duration::ZERO).as_secs_f64();
        assert!((38.0..42.0).contains(&hz), "{hz}");
        let fast = IndicatorFile {
            port: Some("x".into()),
            baud: Some(115200),
            ..Default::default()
        }
        .validate()
        .unwrap();
        let hz = 1.0 / min_cycle(&fast, 2, Duration::ZERO).as_secs_f64();
        assert!((190.0..215.0).contains(&hz), "{hz}");
    }
}

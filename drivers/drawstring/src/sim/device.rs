//! The simulated device's own thread: reads requests from the pty master, answers them with
//! the configured register map after the modelled wire time, and injects faults.

use super::{Draw, Served, Shared, SimFault, SimOptions, ValueSource, new_port};
use crate::config::IndicatorConfig;
use crate::decode::{raw_for, registers_of};
use crate::rtu::{DeviceRequest, exception_reply, parse_request, read_reply, seal};
use crate::timing::{frame_gap, wire_time};
use serialport::TTYPort;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

pub(crate) struct Device {
    pub(crate) cfg: IndicatorConfig,
    pub(crate) opts: SimOptions,
    pub(crate) source: ValueSource,
    pub(crate) shared: Arc<Shared>,
    pub(crate) link: PathBuf,
    pub(crate) draw: Draw,
    pub(crate) started: Instant,
    pub(crate) index: u64,
}

impl Device {
    pub(crate) fn run(mut self, master: TTYPort) {
        let mut port = Some(master);
        let mut buf: Vec<u8> = Vec::with_capacity(256);
        let mut scratch = [0u8; 256];
        while !self.shared.stop.load(Ordering::SeqCst) {
            let requested = self.shared.vanish_request_ms.swap(0, Ordering::SeqCst);
            if requested > 0 {
                self.vanish(&mut port, Duration::from_millis(requested));
                buf.clear();
                continue;
            }
            let Some(p) = port.as_mut() else { break };
            match p.read(&mut scratch) {
                Ok(0) => std::thread::sleep(Duration::from_millis(1)),
                Ok(n) => buf.extend_from_slice(&scratch[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                // No client has the pty open: wait for one.
                Err(_) => std::thread::sleep(Duration::from_millis(2)),
            }
            loop {
                let (req, used) = parse_request(&buf);
                buf.drain(..used);
                let Some(req) = req else { break };
                if let Some(vanish) = self.serve(req, &mut port) {
                    self.vanish(&mut port, vanish);
                    buf.clear();
                    break;
                }
            }
        }
    }

    fn vanish(&mut self, port: &mut Option<TTYPort>, duration: Duration) {
        *port = None;
        let _ = std::fs::remove_file(&self.link);
        let until = Instant::now() + duration;
        while Instant::now() < until && !self.shared.stop.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Ok(p) = new_port(&self.link) {
            *port = Some(p);
            if let Ok(mut r) = self.shared.returned.lock() {
                r.push(Instant::now());
            }
        }
    }

    fn value(&self, index: u64) -> f64 {
        match &self.source {
            ValueSource::Function(f) => f(index, self.started.elapsed()),
            ValueSource::Channel(rx) => *rx.borrow(),
        }
    }

    /// Registers of the configured map for `count` registers from `address`, or None when
    /// any of them does not exist.
    fn registers(&self, address: u16, count: u16, value_regs: &[u16]) -> Option<Vec<u16>> {
        (0..count)
            .map(|k| {
                let a = address.checked_add(k)?;
                if a >= self.cfg.address && a < self.cfg.address + self.cfg.count {
                    return Some(value_regs[usize::from(a - self.cfg.address)]);
                }
                if let Some((_, _, ok)) = self.cfg.status.filter(|s| s.0 == a) {
                    return Some(ok);
                }
                if self.cfg.decimals_register == Some(a) {
                    return Some(DECIMALS);
                }
                // The two registers after the block exist (zero), as on most indicators.
                let (_, hi) = self.cfg.block();
                if a > hi && a - hi <= 2 {
                    return Some(0);
                }
                None
            })
            .collect()
    }

    fn pick_fault(&mut self) -> Option<SimFault> {
        let f = self.opts.faults;
        let u = self.draw.next();
        let mut edge = 0.0;
        for (rate, kind) in [
            (f.garbage, SimFault::Garbage),
            (f.bad_crc, SimFault::BadCrc),
            (f.no_reply, SimFault::NoReply),
            (f.late_reply, SimFault::LateReply),
            (f.exception, SimFault::Exception),
            (f.vanish, SimFault::Vanish),
        ] {
            edge += rate;
            if u < edge {
                return Some(kind);
            }
        }
        None
    }

    /// The correct reply to `req` (from `slave`), and the value registers it serves.
    fn answer(&mut self, req: DeviceRequest, slave: u8, index: u64) -> (Vec<u8>, Option<Vec<u16>>) {
        match req {
            DeviceRequest::Read {
                function,
                address,
                count,
                ..
            } => {
                let decimals = self.cfg.decimals_register.map(|_| DECIMALS);
                let value = self.value(index);
                let value_regs = registers_of(
                    raw_for(&self.cfg, value, decimals),
                    self.cfg.data_type,
                    self.cfg.word_order,
                );
                if function != self.cfg.table.function() {
                    return (exception_reply(slave, function, 0x01), None);
                }
                match self.registers(address, count, &value_regs) {
                    Some(regs) => (read_reply(slave, function, &regs), Some(value_regs)),
                    None => (exception_reply(slave, function, 0x02), None),
                }
            }
            DeviceRequest::WriteSingle { address, value, .. } => {
                if self.cfg.tare != Some((address, value)) {
                    return (exception_reply(slave, 0x06, 0x02), None);
                }
                self.shared.tares.fetch_add(1, Ordering::SeqCst);
                let echo = [
                    vec![slave, 0x06],
                    address.to_be_bytes().to_vec(),
                    value.to_be_bytes().to_vec(),
                ]
                .concat();
                (seal(echo), None)
            }
        }
    }

    /// Applies a drawn fault to `reply`; returns the reply delay and whether the served
    /// registers still reach the client intact.
    fn apply_fault(
        &mut self,
        fault: Option<SimFault>,
        reply: &mut Vec<u8>,
        slave: u8,
    ) -> (Duration, bool) {
        let mut delay = self.opts.latency;
        if self.opts.wire_timing {
            delay +=
                wire_time(&self.cfg, 8) + frame_gap(&self.cfg) + wire_time(&self.cfg, reply.len());
        }
        let intact = match fault {
            Some(SimFault::Garbage) => {
                let n = 3 + (self.draw.next() * 8.0) as usize;
                let mut g: Vec<u8> = (0..n).map(|_| (self.draw.next() * 256.0) as u8).collect();
                // Never start the noise with our own address, so it is plainly noise.
                g[0] = self.cfg.slave_id.wrapping_add(1);
                g.extend_from_slice(reply);
                *reply = g;
                true
            }
            Some(SimFault::BadCrc) => {
                let last = reply.len() - 1;
                reply[last] ^= 0x5A;
                false
            }
            Some(SimFault::NoReply) | Some(SimFault::Vanish) => false,
            // A late reply still carries this request's value: a client that was itself
            // delayed past its deadline may read it in time, and then it is the right answer.
            Some(SimFault::LateReply) => {
                delay = Duration::from_millis(self.cfg.timeout_ms) + self.opts.late_by;
                true
            }
            Some(SimFault::Exception) => {
                *reply = exception_reply(slave, self.cfg.table.function(), 0x06);
                false
            }
            None => true,
        };
        (delay, intact)
    }

    /// Answers one request; returns how long to vanish for, if the port is to vanish.
    fn serve(&mut self, req: DeviceRequest, port: &mut Option<TTYPort>) -> Option<Duration> {
        let at = Instant::now();
        let slave = match req {
            DeviceRequest::Read { slave, .. } | DeviceRequest::WriteSingle { slave, .. } => slave,
        };
        if slave != self.cfg.slave_id {
            return None;
        }
        let index = self.index;
        self.index += 1;
        let (mut reply, served) = self.answer(req, slave, index);
        let fault = self.pick_fault();
        let (delay, intact) = self.apply_fault(fault, &mut reply, slave);
        if let Ok(mut log) = self.shared.log.lock() {
            log.push(Served {
                index,
                registers: served.filter(|_| intact),
                fault,
                at,
            });
        }
        match fault {
            Some(SimFault::NoReply) => return None,
            Some(SimFault::Vanish) => return Some(self.opts.vanish_for),
            _ => {}
        }
        let until = at + delay;
        let now = Instant::now();
        if until > now {
            std::thread::sleep(until - now);
        }
        if let Some(p) = port.as_mut() {
            let _ = p.write_all(&reply);
            let _ = p.flush();
        }
        None
    }
}

/// Decimals the simulated decimal-point register reports.
const DECIMALS: u16 = 2;

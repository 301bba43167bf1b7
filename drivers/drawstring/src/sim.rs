//! A simulated indicator: a Modbus RTU device on an in-process pseudo-terminal (no root, no
//! kernel module, no external program) serving the configured register map.
//!
//! Its port is a symlink in a directory of the caller's, like a `/dev/serial/by-id` path, so
//! that the port can vanish and come back under the same name. The device runs on its own
//! thread with blocking I/O, which lets it model the wire time of each frame at the
//! configured baud and a device latency to a fraction of a millisecond. Faults are injected
//! by rate: garbage bytes before a reply, a corrupted CRC, no reply, a reply after the
//! client's timeout, an exception reply, and the port vanishing for a while. Every request
//! and what was served for it is logged.

use crate::config::IndicatorConfig;
use crate::decode::{raw_for, registers_of};
use crate::rtu::{DeviceRequest, exception_reply, parse_request, read_reply, seal};
use crate::timing::{frame_gap, wire_time};
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Rates (probabilities per request) of each injected fault.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FaultRates {
    pub garbage: f64,
    pub bad_crc: f64,
    pub no_reply: f64,
    pub late_reply: f64,
    pub exception: f64,
    pub vanish: f64,
}

/// Behaviour of the simulated device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Time from the end of a request (plus t3.5) to the start of the reply.
    pub latency: Duration,
    /// Model the time each frame takes on the wire at the configured baud.
    pub wire_timing: bool,
    pub faults: FaultRates,
    /// A late reply comes this long after the client's timeout.
    pub late_by: Duration,
    /// How long the port stays away when it vanishes.
    pub vanish_for: Duration,
    pub seed: u64,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            latency: Duration::from_millis(2),
            wire_timing: true,
            faults: FaultRates::default(),
            late_by: Duration::from_millis(3),
            vanish_for: Duration::from_millis(500),
            seed: 1,
        }
    }
}

/// Where the simulated value comes from: a function of the request index and the time
/// since start, or the latest value on a channel (e.g. the simulated cell's true length).
#[derive(Clone)]
pub enum ValueSource {
    Function(Arc<dyn Fn(u64, Duration) -> f64 + Send + Sync>),
    Channel(tokio::sync::watch::Receiver<f64>),
}

impl std::fmt::Debug for ValueSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ValueSource::Function(_) => f.write_str("ValueSource::Function"),
            ValueSource::Channel(_) => f.write_str("ValueSource::Channel"),
        }
    }
}

/// A fault the simulator injected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimFault {
    Garbage,
    BadCrc,
    NoReply,
    LateReply,
    Exception,
    Vanish,
}

/// One request the device received and what it served.
#[derive(Debug, Clone, PartialEq)]
pub struct Served {
    /// Index of the request since the device started.
    pub index: u64,
    /// The value registers served (None when no value was served).
    pub registers: Option<Vec<u16>>,
    pub fault: Option<SimFault>,
    /// When the device received the request.
    pub at: Instant,
}

struct Shared {
    stop: AtomicBool,
    vanish_request_ms: AtomicU64,
    log: Mutex<Vec<Served>>,
    returned: Mutex<Vec<Instant>>,
    tares: AtomicU64,
}

/// A running simulated indicator.
pub struct SimIndicator {
    path: PathBuf,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for SimIndicator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimIndicator")
            .field("path", &self.path)
            .finish()
    }
}

/// A tiny deterministic generator for fault draws (SplitMix64).
struct Draw(u64);

impl Draw {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn new_port(link: &Path) -> std::io::Result<TTYPort> {
    let (mut master, slave) = TTYPort::pair().map_err(std::io::Error::other)?;
    let name = slave
        .name()
        .ok_or_else(|| std::io::Error::other("pty without a name"))?;
    drop(slave);
    master
        .set_timeout(Duration::from_millis(5))
        .map_err(std::io::Error::other)?;
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(&name, &tmp)?;
    std::fs::rename(&tmp, link)?;
    Ok(master)
}

impl SimIndicator {
    /// Starts the device; its port appears as `dir/name`.
    pub fn start(
        dir: &Path,
        name: &str,
        cfg: IndicatorConfig,
        opts: SimOptions,
        source: ValueSource,
    ) -> std::io::Result<SimIndicator> {
        let path = dir.join(name);
        let master = new_port(&path)?;
        let shared = Arc::new(Shared {
            stop: AtomicBool::new(false),
            vanish_request_ms: AtomicU64::new(0),
            log: Mutex::new(Vec::new()),
            returned: Mutex::new(Vec::new()),
            tares: AtomicU64::new(0),
        });
        let device = Device {
            cfg,
            opts,
            source,
            shared: shared.clone(),
            link: path.clone(),
            draw: Draw(opts.seed),
            started: Instant::now(),
            index: 0,
        };
        let thread = std::thread::Builder::new()
            .name("sim-indicator".into())
            .spawn(move || device.run(master))?;
        Ok(SimIndicator {
            path,
            shared,
            thread: Some(thread),
        })
    }

    /// The port's path (a symlink to the current pty).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every request received so far.
    pub fn served(&self) -> Vec<Served> {
        self.shared
            .log
            .lock()
            .map(|l| l.clone())
            .unwrap_or_default()
    }

    /// Makes the port vanish now for `duration` (as if the USB adapter were unplugged).
    pub fn vanish(&self, duration: Duration) {
        self.shared
            .vanish_request_ms
            .store(duration.as_millis().max(1) as u64, Ordering::SeqCst);
    }

    /// When the port came back after each vanishing.
    pub fn returns(&self) -> Vec<Instant> {
        self.shared
            .returned
            .lock()
            .map(|r| r.clone())
            .unwrap_or_default()
    }

    /// Tare commands received.
    pub fn tares(&self) -> u64 {
        self.shared.tares.load(Ordering::SeqCst)
    }

    /// Stops the device and removes its port.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

impl Drop for SimIndicator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

struct Device {
    cfg: IndicatorConfig,
    opts: SimOptions,
    source: ValueSource,
    shared: Arc<Shared>,
    link: PathBuf,
    draw: Draw,
    started: Instant,
    index: u64,
}

impl Device {
    fn run(mut self, master: TTYPort) {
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
        let (mut reply, served) = match req {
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
                    (exception_reply(slave, function, 0x01), None)
                } else {
                    match self.registers(address, count, &value_regs) {
                        Some(regs) => (read_reply(slave, function, &regs), Some(value_regs)),
                        None => (exception_reply(slave, function, 0x02), None),
                    }
                }
            }
            DeviceRequest::WriteSingle { address, value, .. } => {
                if self.cfg.tare == Some((address, value)) {
                    self.shared.tares.fetch_add(1, Ordering::SeqCst);
                    (
                        seal(
                            [
                                vec![slave, 0x06],
                                address.to_be_bytes().to_vec(),
                                value.to_be_bytes().to_vec(),
                            ]
                            .concat(),
                        ),
                        None,
                    )
                } else {
                    (exception_reply(slave, 0x06, 0x02), None)
                }
            }
        };
        let fault = self.pick_fault();
        let mut delay = self.opts.latency;
        if self.opts.wire_timing {
            delay +=
                wire_time(&self.cfg, 8) + frame_gap(&self.cfg) + wire_time(&self.cfg, reply.len());
        }
        let mut log_regs = served;
        match fault {
            Some(SimFault::Garbage) => {
                let n = 3 + (self.draw.next() * 8.0) as usize;
                let mut g: Vec<u8> = (0..n).map(|_| (self.draw.next() * 256.0) as u8).collect();
                // Never start the noise with our own address, so it is plainly noise.
                g[0] = self.cfg.slave_id.wrapping_add(1);
                g.extend_from_slice(&reply);
                reply = g;
            }
            Some(SimFault::BadCrc) => {
                let last = reply.len() - 1;
                reply[last] ^= 0x5A;
                log_regs = None;
            }
            Some(SimFault::NoReply) | Some(SimFault::Vanish) => log_regs = None,
            // A late reply still carries this request's value: a client that was itself
            // delayed past its deadline may read it in time, and then it is the right answer.
            Some(SimFault::LateReply) => {
                delay = Duration::from_millis(self.cfg.timeout_ms) + self.opts.late_by;
            }
            Some(SimFault::Exception) => {
                reply = exception_reply(slave, self.cfg.table.function(), 0x06);
                log_regs = None;
            }
            None => {}
        }
        if let Ok(mut log) = self.shared.log.lock() {
            log.push(Served {
                index,
                registers: log_regs,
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

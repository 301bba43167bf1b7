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

mod device;

use device::Device;

use crate::config::IndicatorConfig;
use serialport::{SerialPort, TTYPort};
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

pub(crate) struct Shared {
    pub(crate) stop: AtomicBool,
    pub(crate) vanish_request_ms: AtomicU64,
    pub(crate) log: Mutex<Vec<Served>>,
    pub(crate) returned: Mutex<Vec<Instant>>,
    pub(crate) tares: AtomicU64,
}

/// Makes a running simulated indicator's port vanish (see [`SimIndicator::vanish`]).
#[derive(Clone)]
pub struct VanishHandle(Arc<Shared>);

impl std::fmt::Debug for VanishHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("VanishHandle")
    }
}

impl VanishHandle {
    pub fn vanish(&self, duration: Duration) {
        self.0
            .vanish_request_ms
            .store(duration.as_millis().max(1) as u64, Ordering::SeqCst);
    }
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
pub(crate) struct Draw(pub(crate) u64);

impl Draw {
    pub(crate) fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub(crate) fn new_port(link: &Path) -> std::io::Result<TTYPort> {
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
        self.vanish_handle().vanish(duration);
    }

    /// A handle that makes the port vanish from elsewhere (another task or thread).
    pub fn vanish_handle(&self) -> VanishHandle {
        VanishHandle(self.shared.clone())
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

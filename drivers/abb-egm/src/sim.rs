//! A simulated controller-side EGM sender: streams EgmRobot datagrams to a target at a fixed
//! cycle (4 ms by default) with configurable jitter and packet loss, from its own thread so
//! that the cycle is kept to a fraction of a millisecond. Joint values come from a function
//! of time supplied by the caller (the simulated controller's motion).

use crate::codec::{MciState, MotorState, RapidState, RobotSample, encode_robot};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Joint positions (measured, planned), degrees, at a time since the stream started.
pub type JointSource = Arc<dyn Fn(Duration) -> (Vec<f64>, Vec<f64>) + Send + Sync>;

/// Settings of the simulated stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamOptions {
    pub cycle: Duration,
    /// Each send is delayed by a uniform draw in [0, jitter).
    pub jitter: Duration,
    /// Probability that a datagram is not sent (its sequence number is still used).
    pub loss: f64,
    pub seed: u64,
    /// How many controller milliseconds pass per real millisecond in the header's `tm`
    /// (the controller's cycle clock): a simulated robot that moves faster than real time
    /// keeps its clock at its own pace, so the robot time a run costs reads as a real
    /// cell's. The feedback's wall-clock time (`robot_time_s`) stays real.
    pub clock_scale: f64,
}

impl Default for StreamOptions {
    fn default() -> Self {
        StreamOptions {
            cycle: Duration::from_millis(4),
            jitter: Duration::ZERO,
            loss: 0.0,
            seed: 1,
            clock_scale: 1.0,
        }
    }
}

/// A running stream.
pub struct EgmStream {
    stop: Arc<AtomicBool>,
    sent: Arc<AtomicU64>,
    dropped: Arc<AtomicU64>,
    dropped_seqnos: Arc<std::sync::Mutex<Vec<u32>>>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for EgmStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EgmStream")
            .field("sent", &self.sent())
            .finish()
    }
}

fn draw(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Any free port on the loopback of `target`'s family.
fn loopback_like(target: SocketAddr) -> SocketAddr {
    match target {
        SocketAddr::V4(_) => (std::net::Ipv4Addr::LOCALHOST, 0).into(),
        SocketAddr::V6(_) => (std::net::Ipv6Addr::LOCALHOST, 0).into(),
    }
}

/// Feedback number `seq` at `t` after the start: the joints `(measured, planned)`, the
/// controller's clock running `clock_scale` times the host's.
fn sample_at(
    seq: u32,
    t: Duration,
    (measured, planned): (Vec<f64>, Vec<f64>),
    clock_scale: f64,
) -> RobotSample {
    let wall = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    let (joints_deg, external_deg) = RobotSample::split_axes(&measured);
    RobotSample {
        seqno: seq,
        tm_ms: (t.as_secs_f64() * 1e3 * clock_scale) as u64 as u32,
        joints_deg,
        external_deg,
        planned_deg: planned,
        robot_time_s: Some(wall),
        motor: MotorState::On,
        rapid: RapidState::Running,
        mci: MciState::Running,
        rapid_data: None,
    }
}

impl EgmStream {
    /// Starts streaming to `target`.
    pub fn start(
        target: SocketAddr,
        opts: StreamOptions,
        joints: JointSource,
    ) -> std::io::Result<EgmStream> {
        let socket = UdpSocket::bind(loopback_like(target))?;
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let dropped = Arc::new(AtomicU64::new(0));
        let dropped_seqnos = Arc::new(std::sync::Mutex::new(Vec::new()));
        let (s, n, d, ds) = (
            stop.clone(),
            sent.clone(),
            dropped.clone(),
            dropped_seqnos.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("sim-egm".into())
            .spawn(move || {
                let start = Instant::now();
                let mut rng = opts.seed;
                let mut seq: u32 = 1;
                let mut next = start;
                while !s.load(Ordering::SeqCst) {
                    next += opts.cycle;
                    let jitter = opts.jitter.mul_f64(draw(&mut rng));
                    let at = next + jitter;
                    let now = Instant::now();
                    if at > now {
                        std::thread::sleep(at - now);
                    }
                    let t = start.elapsed();
                    let sample = sample_at(seq, t, joints(t), opts.clock_scale);
                    seq = seq.wrapping_add(1).max(1);
                    if draw(&mut rng) < opts.loss {
                        d.fetch_add(1, Ordering::SeqCst);
                        if let Ok(mut v) = ds.lock() {
                            v.push(sample.seqno);
                        }
                        continue;
                    }
                    if socket.send_to(&encode_robot(&sample), target).is_ok() {
                        n.fetch_add(1, Ordering::SeqCst);
                    }
                }
            })?;
        Ok(EgmStream {
            stop,
            sent,
            dropped,
            dropped_seqnos,
            thread: Some(thread),
        })
    }

    /// Datagrams sent so far.
    pub fn sent(&self) -> u64 {
        self.sent.load(Ordering::SeqCst)
    }

    /// Datagrams deliberately dropped (simulated loss).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::SeqCst)
    }

    /// Sequence numbers deliberately dropped so far.
    pub fn dropped_seqnos(&self) -> Vec<u32> {
        self.dropped_seqnos
            .lock()
            .map(|v| v.clone())
            .unwrap_or_default()
    }

    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for EgmStream {
    fn drop(&mut self) {
        self.halt();
    }
}

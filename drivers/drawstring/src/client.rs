//! The async indicator client: one request at a time, every wait bounded, every fault
//! counted, and a resynchronisation after each fault so that a late reply can never be
//! taken as the answer to a later request.
//!
//! The client talks over any async byte stream that an [`Opener`] opens (and reopens after
//! a loss): a tokio-serial port in service ([`SerialOpener`]), an in-memory duplex in tests.
//!
//! The RTU framing is this crate's own ([`crate::rtu`]) rather than tokio-modbus's client:
//! the 0.17 client has no timeouts, hands a late reply to the next request, drops noise
//! bytes without telling the caller, and fails the call after a decode error; this driver
//! has to count and bound all of that.

use crate::config::IndicatorConfig;
use crate::decode::{engineering, raw_value};
use crate::reading::{Fault, FaultCounts, Reading, Stamp};
use crate::rtu::{Expect, Parsed, parse_reply, read_request, write_single_request};
use crate::timing::frame_gap;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::time::{Instant, sleep_until, timeout_at};
use tokio_serial::{SerialPort, SerialPortBuilderExt, SerialStream};

/// Errors opening the port at start (the device named).
#[derive(Debug, thiserror::Error)]
#[error("cannot open indicator port {port}: {reason}")]
pub struct OpenError {
    pub port: String,
    pub reason: String,
}

/// Registers read in one request: the value, and the status and decimals registers when
/// they lie close enough to share the request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Block {
    start: u16,
    count: u16,
}

fn block_of(cfg: &IndicatorConfig) -> Block {
    let (lo, hi) = cfg.block();
    Block {
        start: lo,
        count: hi - lo + 1,
    }
}

/// Opens the byte stream to the indicator, at start and again after the port was lost.
pub trait Opener {
    type Stream: AsyncRead + AsyncWrite + Unpin + Send;

    /// Opens the stream for `cfg`, with no bytes from before pending.
    fn open(&mut self, cfg: &IndicatorConfig) -> Result<Self::Stream, OpenError>;

    /// Reads what is waiting in `stream` without waiting: `WouldBlock` when nothing is.
    /// The default polls the read once; a serial port asks the device directly.
    fn try_read(stream: &mut Self::Stream, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut read = tokio::io::ReadBuf::new(buf);
        let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
        match std::pin::Pin::new(stream).poll_read(&mut cx, &mut read) {
            std::task::Poll::Ready(Ok(())) => Ok(read.filled().len()),
            std::task::Poll::Ready(Err(e)) => Err(e),
            std::task::Poll::Pending => Err(std::io::ErrorKind::WouldBlock.into()),
        }
    }
}

/// The serial port the configuration names.
#[derive(Debug, Clone, Copy, Default)]
pub struct SerialOpener;

impl Opener for SerialOpener {
    type Stream = SerialStream;

    fn open(&mut self, cfg: &IndicatorConfig) -> Result<SerialStream, OpenError> {
        open_port(cfg)
    }

    fn try_read(stream: &mut SerialStream, buf: &mut [u8]) -> std::io::Result<usize> {
        stream.try_read(buf)
    }
}

/// The tare command could not be sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TareError {
    /// The configuration names no tare register.
    #[error("no tare command configured (tare_register, tare_value in [indicator])")]
    NotConfigured,
    #[error(transparent)]
    Fault(#[from] Fault),
}

/// A drawstring indicator on a serial line (or any stream an [`Opener`] gives).
pub struct Indicator<O: Opener = SerialOpener> {
    cfg: IndicatorConfig,
    opener: O,
    port: Option<O::Stream>,
    block: Block,
    buf: Vec<u8>,
    seq: u64,
    faults: FaultCounts,
    consecutive: u32,
    /// Earliest time the next request may start (t3.5 after the last byte on the line).
    next_send: Instant,
    backoff: Duration,
}

fn open_port(cfg: &IndicatorConfig) -> Result<SerialStream, OpenError> {
    let parity = match cfg.parity {
        crate::config::Parity::None => tokio_serial::Parity::None,
        crate::config::Parity::Even => tokio_serial::Parity::Even,
        crate::config::Parity::Odd => tokio_serial::Parity::Odd,
    };
    let data_bits = match cfg.data_bits {
        5 => tokio_serial::DataBits::Five,
        6 => tokio_serial::DataBits::Six,
        7 => tokio_serial::DataBits::Seven,
        _ => tokio_serial::DataBits::Eight,
    };
    let stop_bits = if cfg.stop_bits == 2 {
        tokio_serial::StopBits::Two
    } else {
        tokio_serial::StopBits::One
    };
    let port = tokio_serial::new(&cfg.port, cfg.baud)
        .data_bits(data_bits)
        .parity(parity)
        .stop_bits(stop_bits)
        .open_native_async()
        .map_err(|e| OpenError {
            port: cfg.port.clone(),
            reason: e.to_string(),
        })?;
    // Opening does not flush: bytes left from before (power-up noise) would corrupt the
    // first transaction.
    let _ = port.clear(tokio_serial::ClearBuffer::All);
    Ok(port)
}

impl<O: Opener> std::fmt::Debug for Indicator<O> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Indicator")
            .field("port", &self.cfg.port)
            .field("open", &self.port.is_some())
            .field("requests", &self.seq)
            .field("faults", &self.faults)
            .finish()
    }
}

impl Indicator<SerialOpener> {
    /// Opens the port named in the configuration.
    pub fn open(cfg: IndicatorConfig) -> Result<Indicator, OpenError> {
        Indicator::with_opener(cfg, SerialOpener)
    }
}

impl<O: Opener> Indicator<O> {
    /// Opens the stream `opener` gives for `cfg`.
    pub fn with_opener(cfg: IndicatorConfig, mut opener: O) -> Result<Indicator<O>, OpenError> {
        let port = opener.open(&cfg)?;
        Ok(Indicator {
            block: block_of(&cfg),
            cfg,
            opener,
            port: Some(port),
            buf: Vec::with_capacity(64),
            seq: 0,
            faults: FaultCounts::default(),
            consecutive: 0,
            next_send: Instant::now(),
            backoff: Duration::from_millis(50),
        })
    }

    pub fn config(&self) -> &IndicatorConfig {
        &self.cfg
    }

    /// Fault counts since the driver started.
    pub fn faults(&self) -> FaultCounts {
        self.faults
    }

    /// Requests sent so far.
    pub fn requests(&self) -> u64 {
        self.seq
    }

    fn timeout(&self) -> Duration {
        Duration::from_millis(self.cfg.timeout_ms)
    }

    /// Makes sure a port is open, reopening with exponential backoff after a loss.
    async fn ensure_port(&mut self) -> Result<(), Fault> {
        if self.port.is_some() {
            return Ok(());
        }
        match self.opener.open(&self.cfg) {
            Ok(p) => {
                self.port = Some(p);
                self.faults.reopens += 1;
                self.backoff = Duration::from_millis(50);
                self.buf.clear();
                Ok(())
            }
            Err(e) => {
                tokio::time::sleep(self.backoff).await;
                self.backoff = (self.backoff * 2).min(Duration::from_secs(1));
                let f = Fault::PortLost(e.reason);
                self.faults.count(&f);
                Err(f)
            }
        }
    }

    fn lose_port(&mut self, why: String) -> Fault {
        self.port = None;
        self.buf.clear();
        let f = Fault::PortLost(why);
        self.faults.count(&f);
        f
    }

    /// Waits until the line has been quiet for t3.5 since the last byte. The runtime's
    /// timer has millisecond granularity, so the wait may end up to a millisecond late;
    /// only a last stretch under 50 us is a cooperative spin. (Spinning the whole gap gets
    /// closer to the wire limit but costs a large share of a core at high baud rates.)
    async fn wait_gap(&self) {
        if self.next_send > Instant::now() + Duration::from_micros(50) {
            sleep_until(self.next_send).await;
        }
        while Instant::now() < self.next_send {
            tokio::task::yield_now().await;
        }
    }

    /// Discards whatever is waiting in the input, counting it.
    fn discard_pending(&mut self) -> Result<(), Fault> {
        let Some(port) = self.port.as_mut() else {
            return Ok(());
        };
        let mut scratch = [0u8; 256];
        loop {
            match O::try_read(port, &mut scratch) {
                Ok(0) => return Err(self.lose_port("end of file".into())),
                Ok(n) => self.faults.garbage_bytes += n as u64,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) => return Err(self.lose_port(e.to_string())),
            }
        }
    }

    /// After a fault: read and discard until the line has been silent for
    /// `resync_quiet_ms` (so a late reply is swallowed here), bounded to ten quiet periods;
    /// reopen the port after too many consecutive faults.
    async fn resync(&mut self) {
        self.faults.resyncs += 1;
        self.consecutive += 1;
        let quiet = Duration::from_millis(self.cfg.resync_quiet_ms);
        let give_up = Instant::now() + 10 * quiet;
        let mut scratch = [0u8; 256];
        while let Some(port) = self.port.as_mut() {
            match timeout_at(
                (Instant::now() + quiet).min(give_up),
                port.read(&mut scratch),
            )
            .await
            {
                Err(_) => break,
                Ok(Ok(0)) => {
                    self.lose_port("end of file".into());
                }
                Ok(Ok(n)) => {
                    self.faults.garbage_bytes += n as u64;
                    if Instant::now() >= give_up {
                        break;
                    }
                }
                Ok(Err(e)) => {
                    self.lose_port(e.to_string());
                }
            }
        }
        self.buf.clear();
        self.next_send = Instant::now() + frame_gap(&self.cfg);
        if self.consecutive >= self.cfg.reopen_after_errors && self.port.is_some() {
            self.port = None;
            self.consecutive = 0;
        }
    }

    /// The reply to `expect` in the buffer, taken out of it, with the bytes skipped before
    /// it; `None` while it is incomplete.
    fn take_reply(&mut self, expect: &Expect) -> Option<(usize, Result<Vec<u16>, Fault>)> {
        let (skipped, used, result) = match parse_reply(&self.buf, expect) {
            Parsed::Incomplete { .. } => return None,
            Parsed::Registers {
                skipped,
                values,
                used,
            } => (skipped, used, Ok(values)),
            Parsed::Exception {
                skipped,
                code,
                used,
            } => (skipped, used, Err(Fault::Exception(code))),
            Parsed::BadCrc { skipped, used } => (skipped, used, Err(Fault::BadCrc)),
        };
        self.buf.drain(..used);
        Some((skipped, result))
    }

    /// Sends `request` and waits for the reply `expect`, bounded by the timeout.
    async fn transact(
        &mut self,
        request: &[u8],
        expect: Expect,
    ) -> Result<(Vec<u16>, Stamp, Stamp), Fault> {
        self.ensure_port().await?;
        self.wait_gap().await;
        self.discard_pending()?;
        self.buf.clear();
        let sent = Stamp::now();
        let deadline = Instant::now() + self.timeout();
        let port = self
            .port
            .as_mut()
            .ok_or_else(|| Fault::PortLost("closed".into()))?;
        if let Err(e) = port.write_all(request).await {
            return Err(self.lose_port(e.to_string()));
        }
        self.seq += 1;
        let mut scratch = [0u8; 256];
        loop {
            let port = self
                .port
                .as_mut()
                .ok_or_else(|| Fault::PortLost("closed".into()))?;
            let n = match timeout_at(deadline, port.read(&mut scratch)).await {
                Err(_) => return Err(Fault::Timeout),
                Ok(Ok(0)) => return Err(self.lose_port("end of file".into())),
                Ok(Ok(n)) => n,
                Ok(Err(e)) => return Err(self.lose_port(e.to_string())),
            };
            let received = Stamp::now();
            self.buf.extend_from_slice(&scratch[..n]);
            let Some((skipped, result)) = self.take_reply(&expect) else {
                continue;
            };
            let result = result.map(|values| (values, sent, received));
            if skipped > 0 {
                self.faults.garbage_events += 1;
                self.faults.garbage_bytes += skipped as u64;
            }
            self.next_send = Instant::now() + frame_gap(&self.cfg);
            return result;
        }
    }

    /// Reads the indicator once. On any fault the driver resynchronises before returning
    /// it, and the fault is counted.
    pub async fn read(&mut self) -> Result<Reading, Fault> {
        let fc = self.cfg.table.function();
        let Block { start, mut count } = self.block;
        // Cycle the reply length over three values: a late reply to either of the two
        // previous requests cannot parse as the answer to this one.
        let extra = if self.cfg.stale_guard {
            (self.seq % 3) as u16
        } else {
            0
        };
        if start.checked_add(count + extra).is_some() {
            count += extra;
        }
        let request = read_request(self.cfg.slave_id, fc, start, count);
        let expect = Expect::Registers {
            slave: self.cfg.slave_id,
            function: fc,
            count,
        };
        let garbage_before = self.faults.garbage_events;
        let outcome = self.transact(&request, expect).await;
        let result =
            outcome.and_then(|(regs, sent, received)| self.interpret(&regs, sent, received));
        match &result {
            Ok(_) if self.faults.garbage_events == garbage_before => self.consecutive = 0,
            Ok(_) => self.resync().await,
            Err(f) => {
                if !matches!(f, Fault::PortLost(_)) {
                    self.faults.count(f);
                    self.resync().await;
                }
            }
        }
        result
    }

    fn interpret(&self, regs: &[u16], sent: Stamp, received: Stamp) -> Result<Reading, Fault> {
        let at = |addr: u16| regs.get(usize::from(addr - self.block.start)).copied();
        let value_regs: Vec<u16> = (0..self.cfg.count)
            .filter_map(|k| at(self.cfg.address + k))
            .collect();
        let raw =
            raw_value(&value_regs, self.cfg.data_type, self.cfg.word_order).ok_or(Fault::Decode)?;
        let decimals = self.cfg.decimals_register.and_then(at);
        if let Some((reg, mask, ok)) = self.cfg.status {
            match at(reg) {
                Some(status) if status & mask != ok => return Err(Fault::InvalidStatus { status }),
                _ => {}
            }
        }
        Ok(Reading {
            seq: self.seq - 1,
            value: engineering(&self.cfg, raw, decimals),
            registers: value_regs,
            sent,
            received,
        })
    }

    /// Sends the configured tare (zero) command.
    pub async fn tare(&mut self) -> Result<(), TareError> {
        let Some((register, value)) = self.cfg.tare else {
            return Err(TareError::NotConfigured);
        };
        let request = write_single_request(self.cfg.slave_id, register, value);
        let expect = Expect::Echo {
            slave: self.cfg.slave_id,
            address: register,
            value,
        };
        match self.transact(&request, expect).await {
            Ok(_) => Ok(()),
            Err(f) => {
                if !matches!(f, Fault::PortLost(_)) {
                    self.faults.count(&f);
                    self.resync().await;
                }
                Err(f.into())
            }
        }
    }
}

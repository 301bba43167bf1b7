//! The log's writer thread. The run loop serialises each message and hands it over; chunk
//! compression, file writes and the periodic sync happen on this thread, so that a slow
//! disk never delays the loop that receives, stamps and sorts the cell's datagrams and
//! readings. Messages are handed over in batches (at the loop's 50 ms tick, or every 1024
//! messages), so that the thread wakes a few times a second rather than once per message.
//! The loop decides when to split; this thread finishes one file and opens the next, each
//! with its own `/run` message.

use crate::recorder::{FileHead, RecordError, Recorder, RecorderOptions};
use crate::records::{RunMsg, Topic};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Instant;

/// One serialised message.
#[derive(Debug)]
struct Msg {
    topic: Topic,
    log_ns: u64,
    publish_ns: u64,
    data: Vec<u8>,
}

/// Messages handed over at once.
const BATCH: usize = 1024;

enum Cmd {
    Write(Vec<Msg>),
    /// Finish the current file and continue in `target`, starting with `run`.
    Split {
        target: PathBuf,
        run: Vec<u8>,
    },
}

/// Finished files, or the first write error.
type Outcome = Result<Vec<PathBuf>, RecordError>;

/// A copy of every message as it is logged (topic, log time, JSON bytes), for a live view.
/// It must not block: it runs in the loop that stamps arriving data.
pub type Tap = Box<dyn FnMut(Topic, u64, &[u8]) + Send>;

/// The run loop's end of the writer thread.
pub struct LogWriter {
    tx: Option<mpsc::Sender<Cmd>>,
    thread: Option<JoinHandle<Outcome>>,
    opts: RecorderOptions,
    target: PathBuf,
    bytes: u64,
    opened: Instant,
    pending: Vec<Msg>,
    /// The current file's `/run` message, which a tap set later is given first.
    run: Vec<u8>,
    tap: Option<Tap>,
}

impl std::fmt::Debug for LogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter")
            .field("target", &self.target)
            .field("bytes", &self.bytes)
            .field("pending", &self.pending.len())
            .field("tap", &self.tap.is_some())
            .finish_non_exhaustive()
    }
}

fn json<T: Serialize>(target: &Path, msg: &T) -> Result<Vec<u8>, RecordError> {
    serde_json::to_vec(msg).map_err(|e| RecordError {
        path: target.display().to_string(),
        message: e.to_string(),
    })
}

/// Opens `target`, writes its `/run` message and syncs it.
fn open(
    target: &Path,
    opts: &RecorderOptions,
    head: &FileHead,
    run: &[u8],
) -> Result<Recorder, RecordError> {
    let mut rec = Recorder::create(target, opts.clone(), head)?;
    let now = hostclock::Stamp::now().wall_ns;
    rec.write_raw(Topic::Run, now, now, run)?;
    rec.flush()?;
    Ok(rec)
}

fn serve(
    mut rec: Recorder,
    opts: RecorderOptions,
    head: FileHead,
    rx: mpsc::Receiver<Cmd>,
) -> Outcome {
    let mut files = Vec::new();
    loop {
        match rx.recv_timeout(rec.until_flush()) {
            Ok(Cmd::Write(batch)) => {
                for m in batch {
                    rec.write_raw(m.topic, m.log_ns, m.publish_ns, &m.data)?;
                }
            }
            Ok(Cmd::Split { target, run }) => {
                files.push(rec.finish()?);
                rec = open(&target, &opts, &head, &run)?;
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                files.push(rec.finish()?);
                return Ok(files);
            }
        }
        rec.maybe_flush()?;
    }
}

impl LogWriter {
    /// Opens the first file here (so that its errors come back at once), then hands it to
    /// the writer thread.
    pub fn start(
        target: &Path,
        opts: RecorderOptions,
        head: FileHead,
        run: &RunMsg,
    ) -> Result<LogWriter, RecordError> {
        let run = json(target, run)?;
        let rec = open(target, &opts, &head, &run)?;
        let (tx, rx) = mpsc::channel();
        let o = opts.clone();
        let thread = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || serve(rec, o, head, rx))
            .map_err(|e| RecordError {
                path: target.display().to_string(),
                message: format!("cannot start the writer thread: {e}"),
            })?;
        Ok(LogWriter {
            tx: Some(tx),
            thread: Some(thread),
            opts,
            target: target.to_path_buf(),
            bytes: 0,
            opened: Instant::now(),
            pending: Vec::with_capacity(BATCH),
            run,
            tap: None,
        })
    }

    /// Copies every message from now on to `tap`, starting with the file's `/run`.
    pub fn set_tap(&mut self, mut tap: Tap) {
        tap(Topic::Run, hostclock::Stamp::now().wall_ns, &self.run);
        self.tap = Some(tap);
    }

    /// The file being written.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Queues one message; `log_ns` is the host wall clock at receipt, `publish_ns` the
    /// source's own time where known (else the same). A failed writer gives its error (at
    /// the next hand-over).
    pub fn write<T: Serialize>(
        &mut self,
        topic: Topic,
        log_ns: u64,
        publish_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        let data = json(&self.target, msg)?;
        if let Some(tap) = self.tap.as_mut() {
            tap(topic, log_ns, &data);
        }
        // Record header plus message header, as the file will hold them.
        self.bytes += data.len() as u64 + 31;
        self.pending.push(Msg {
            topic,
            log_ns,
            publish_ns,
            data,
        });
        if self.pending.len() >= BATCH {
            self.hand_over()?;
        }
        Ok(())
    }

    /// Hands the queued messages to the writer thread (the loop calls this every tick).
    pub fn hand_over(&mut self) -> Result<(), RecordError> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH));
        self.send(Cmd::Write(batch))
    }

    /// Whether the current file has reached its size or duration limit.
    pub fn should_split(&self) -> bool {
        self.opts.split_bytes.is_some_and(|b| self.bytes >= b)
            || self
                .opts
                .split_after
                .is_some_and(|d| self.opened.elapsed() >= d)
    }

    /// Ends the current file and continues in `target`, headed by `run`.
    pub fn split(&mut self, target: &Path, run: &RunMsg) -> Result<(), RecordError> {
        self.hand_over()?;
        let run = json(target, run)?;
        if let Some(tap) = self.tap.as_mut() {
            tap(Topic::Run, hostclock::Stamp::now().wall_ns, &run);
        }
        self.run = run.clone();
        self.send(Cmd::Split {
            target: target.to_path_buf(),
            run,
        })?;
        self.target = target.to_path_buf();
        self.bytes = 0;
        self.opened = Instant::now();
        Ok(())
    }

    fn send(&mut self, cmd: Cmd) -> Result<(), RecordError> {
        match self.tx.as_ref().map(|tx| tx.send(cmd)) {
            Some(Ok(())) => Ok(()),
            _ => Err(self.finish().err().unwrap_or_else(|| RecordError {
                path: self.target.display().to_string(),
                message: "the log writer has stopped".into(),
            })),
        }
    }

    /// Finishes the last file and waits for the thread; gives every finished file.
    pub fn finish(&mut self) -> Outcome {
        if let (false, Some(tx)) = (self.pending.is_empty(), self.tx.as_ref()) {
            let batch = std::mem::take(&mut self.pending);
            let _ = tx.send(Cmd::Write(batch));
        }
        self.tx = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(outcome)) => outcome,
            Some(Err(_)) => Err(RecordError {
                path: self.target.display().to_string(),
                message: "the log writer thread panicked".into(),
            }),
            None => Ok(Vec::new()),
        }
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

//! The MCAP writer of one file: written as NAME.mcap.active and renamed to NAME.mcap once
//! finished, chunks closed and synced at least once per flush interval (a crash loses at
//! most that much), each file self-describing (schemas, metadata and the configuration
//! attached). `log_writer` runs it on its own thread and splits a run into files.

use crate::records::Topic;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How files are written.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    pub compression: Option<mcap::Compression>,
    pub flush_interval: Duration,
    /// Split after this many bytes / this long (None = never).
    pub split_bytes: Option<u64>,
    pub split_after: Option<Duration>,
}

/// What goes at the head of every file besides the `/run` message.
#[derive(Debug, Clone, PartialEq)]
pub struct FileHead {
    /// Metadata records: name → key/value map.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Files attached to every file of the run: the configuration as written, the robot
    /// as URDF, ...
    pub attachments: Vec<HeadAttachment>,
}

/// A text file attached at the head of every log file.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadAttachment {
    pub name: String,
    /// Its media type (`application/toml`, `application/xml`).
    pub media_type: String,
    pub text: String,
}

/// A write failure, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct RecordError {
    pub path: String,
    pub message: String,
}

/// The open file and its channels.
pub struct Recorder {
    opts: RecorderOptions,
    writer: Option<Writer<BufWriter<File>>>,
    sync: File,
    channels: HashMap<Topic, u16>,
    sequence: HashMap<Topic, u32>,
    active: PathBuf,
    target: PathBuf,
    last_flush: Instant,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("active", &self.active)
            .finish()
    }
}

/// NAME.mcap → NAME.mcap.active.
pub fn active_path(target: &Path) -> PathBuf {
    let mut s = target.as_os_str().to_owned();
    s.push(".active");
    PathBuf::from(s)
}

/// The path of split number `index` (0 = the path itself): NAME-001.mcap, ...
pub fn split_path(first: &Path, index: u32) -> PathBuf {
    if index == 0 {
        return first.to_path_buf();
    }
    let stem = first
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "acq".into());
    first.with_file_name(format!("{stem}-{index:03}.mcap"))
}

/// The directory a file is in (`.` for a bare name).
pub fn directory_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Directory syncs done by this process (for tests: a sync cannot be seen otherwise).
static DIR_SYNCS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Directory syncs done by this process so far.
pub fn dir_syncs() -> u64 {
    DIR_SYNCS.load(std::sync::atomic::Ordering::Relaxed)
}

/// Syncs the directory holding `path`, so that a power cut cannot lose the file's creation
/// or its rename.
pub fn sync_parent(path: &Path) -> Result<(), RecordError> {
    let dir = directory_of(path);
    File::open(&dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| err(&dir, format!("cannot sync the directory: {e}")))?;
    DIR_SYNCS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    Ok(())
}

/// Files of an earlier run that a run writing `first` (and its splits) would collide with:
/// `first` itself, any `STEM-NNN.mcap`, and their `.active` files (a symbolic link counts,
/// even one that points nowhere: a new file cannot take its name).
pub fn existing_logs(first: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = [first.to_path_buf(), active_path(first)]
        .into_iter()
        .filter(|p| p.symlink_metadata().is_ok())
        .collect();
    let stem = first
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "acq".into());
    let dir = directory_of(first);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return out;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let rest = name.strip_prefix(&format!("{stem}-")).unwrap_or("");
        let digits = rest
            .strip_suffix(".mcap")
            .or_else(|| rest.strip_suffix(".mcap.active"));
        if digits.is_some_and(|d| d.len() == 3 && d.bytes().all(|b| b.is_ascii_digit())) {
            out.push(dir.join(name));
        }
    }
    out.sort();
    out
}

/// A write failure caused by `e`, told with every cause down to the OS error (a full disk
/// says "No space left on device", not only that a write failed).
fn failed(path: &Path, e: &dyn std::error::Error) -> RecordError {
    let mut message = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !message.contains(&text) {
            message = format!("{message}: {text}");
        }
        cause = c.source();
    }
    err(path, message)
}

fn err(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Adds a schema and a channel per topic; returns each topic's channel.
fn add_channels(
    writer: &mut Writer<BufWriter<File>>,
    active: &Path,
) -> Result<HashMap<Topic, u16>, RecordError> {
    let mut channels = HashMap::new();
    for topic in Topic::ALL {
        let (name, schema) = topic.schema();
        let sid = writer
            .add_schema(name, "jsonschema", schema.as_bytes())
            .map_err(|e| failed(active, &e))?;
        let cid = writer
            .add_channel(sid, topic.name(), "json", &BTreeMap::new())
            .map_err(|e| failed(active, &e))?;
        channels.insert(topic, cid);
    }
    Ok(channels)
}

/// Writes the head's metadata and attachments.
fn write_head(
    writer: &mut Writer<BufWriter<File>>,
    head: &FileHead,
    active: &Path,
) -> Result<(), RecordError> {
    let now_ns = hostclock::Stamp::now().wall_ns;
    for (name, map) in &head.metadata {
        writer
            .write_metadata(&Metadata {
                name: name.clone(),
                metadata: map.clone(),
            })
            .map_err(|e| failed(active, &e))?;
    }
    for a in &head.attachments {
        writer
            .attach(&Attachment {
                log_time: now_ns,
                create_time: now_ns,
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                data: std::borrow::Cow::Borrowed(a.text.as_bytes()),
            })
            .map_err(|e| failed(active, &e))?;
    }
    Ok(())
}

impl Recorder {
    /// Creates `target` (as its `.active` file) and writes the head.
    pub fn create(
        target: &Path,
        opts: RecorderOptions,
        head: &FileHead,
    ) -> Result<Recorder, RecordError> {
        let active = active_path(target);
        if target.exists() {
            return Err(err(target, "exists already; refusing to overwrite a log"));
        }
        if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| err(dir, format!("cannot create: {e}")))?;
        }
        // Never truncate a file that exists (a split of an earlier run, say).
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&active)
            .map_err(|e| err(&active, format!("cannot create: {e}")))?;
        sync_parent(&active)?;
        let sync = file.try_clone().map_err(|e| failed(&active, &e))?;
        let mut writer = WriteOptions::new()
            .compression(opts.compression)
            .compression_threads(0)
            .library(concat!("cablecal ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| failed(&active, &e))?;
        let channels = add_channels(&mut writer, &active)?;
        write_head(&mut writer, head, &active)?;
        Ok(Recorder {
            opts,
            writer: Some(writer),
            sync,
            channels,
            sequence: HashMap::new(),
            active,
            target: target.to_path_buf(),
            last_flush: Instant::now(),
        })
    }

    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Writes one message; `log_ns` is the host wall clock at receipt, `publish_ns` the
    /// source's own time where known (else the same).
    pub fn write<T: Serialize>(
        &mut self,
        topic: Topic,
        log_ns: u64,
        publish_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        let data = serde_json::to_vec(msg).map_err(|e| failed(&self.active, &e))?;
        self.write_raw(topic, log_ns, publish_ns, &data)
    }

    /// Writes one message already serialised as JSON.
    pub fn write_raw(
        &mut self,
        topic: Topic,
        log_ns: u64,
        publish_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let seq = self.sequence.entry(topic).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = MessageHeader {
            channel_id: self.channels[&topic],
            sequence: *seq,
            log_time: log_ns,
            publish_time: publish_ns,
        };
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| err(&self.active, "already finished"))?;
        w.write_to_known_channel(&header, data)
            .map_err(|e| failed(&self.active, &e))
    }

    /// Time until the next flush is due.
    pub fn until_flush(&self) -> Duration {
        self.opts
            .flush_interval
            .saturating_sub(self.last_flush.elapsed())
    }

    /// Closes the chunk and pushes it to the disk if the flush interval has passed.
    pub fn maybe_flush(&mut self) -> Result<(), RecordError> {
        if self.until_flush().is_zero() {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the chunk, flushes and syncs the file's data.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.last_flush = Instant::now();
        if let Some(w) = self.writer.as_mut() {
            w.flush().map_err(|e| failed(&self.active, &e))?;
            self.sync
                .sync_data()
                .map_err(|e| err(&self.active, format!("sync: {e}")))?;
        }
        Ok(())
    }

    /// Writes the summary and footer, then renames NAME.mcap.active to NAME.mcap.
    pub fn finish(&mut self) -> Result<PathBuf, RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(self.target.clone());
        };
        w.finish().map_err(|e| failed(&self.active, &e))?;
        let mut inner = w.into_inner();
        std::io::Write::flush(&mut inner).map_err(|e| failed(&self.active, &e))?;
        self.sync.sync_all().map_err(|e| failed(&self.active, &e))?;
        if self.target.exists() {
            return Err(err(
                &self.target,
                "exists already; the log stays in its .active file",
            ));
        }
        std::fs::rename(&self.active, &self.target).map_err(|e| failed(&self.target, &e))?;
        sync_parent(&self.target)?;
        Ok(self.target.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> RecorderOptions {
        RecorderOptions {
            compression: None,
            flush_interval: Duration::from_secs(1),
            split_bytes: None,
            split_after: None,
        }
    }

    fn head() -> FileHead {
        FileHead {
            metadata: Vec::new(),
            attachments: Vec::new(),
        }
    }

    #[test]
    fn the_directory_is_synced_after_the_log_is_created_and_after_it_is_renamed() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("synced.mcap");
        let before = dir_syncs();
        let mut rec = Recorder::create(&target, options(), &head()).unwrap();
        assert!(dir_syncs() > before, "after the creation");
        let created = dir_syncs();
        rec.finish().unwrap();
        assert!(dir_syncs() > created, "after the rename");
    }

    #[test]
    fn a_full_disk_is_named_down_to_the_os_error() {
        let full = std::io::Error::from_raw_os_error(28);
        let e = failed(Path::new("run.mcap.active"), &mcap::McapError::Io(full));
        assert!(e.to_string().contains("No space left on device"), "{e}");
        assert!(e.to_string().starts_with("run.mcap.active: "), "{e}");
    }

    #[test]
    fn every_split_and_active_file_of_an_earlier_run_is_found() {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("run.mcap");
        assert!(existing_logs(&first).is_empty());
        for name in [
            "run-001.mcap.active",
            "run-012.mcap",
            "other-001.mcap",
            "run-1.mcap",
        ] {
            std::fs::write(dir.path().join(name), b"x").unwrap();
        }
        let found: Vec<String> = existing_logs(&first)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(found, ["run-001.mcap.active", "run-012.mcap"]);
    }

    #[test]
    fn an_existing_active_file_is_never_truncated() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("run-001.mcap");
        std::fs::write(active_path(&target), b"earlier data").unwrap();
        let e = Recorder::create(&target, options(), &head()).unwrap_err();
        assert!(e.to_string().contains("cannot create"), "{e}");
        assert_eq!(
            std::fs::read(active_path(&target)).unwrap(),
            b"earlier data"
        );
    }

    #[test]
    fn finishing_never_renames_over_an_existing_log() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("run.mcap");
        let mut rec = Recorder::create(&target, options(), &head()).unwrap();
        std::fs::write(&target, b"someone else's").unwrap();
        assert!(rec.finish().is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"someone else's");
        assert!(
            active_path(&target).exists(),
            "the log stays in its .active file"
        );
        sync_parent(&target).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_dangling_active_link_is_an_existing_log() {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("run.mcap");
        std::os::unix::fs::symlink(dir.path().join("elsewhere"), active_path(&first)).unwrap();
        assert_eq!(existing_logs(&first), vec![active_path(&first)]);
    }
}

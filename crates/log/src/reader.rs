//! Reading the acquisition daemon's MCAP logs: the stored measurement points (default), or
//! points re-derived from the raw streams by the daemon's own window logic. A file cut off
//! by a crash is read up to its last complete chunk, and says so.

use crate::measure::{EgmSample, LengthSample, Measured, Measurer, Outcome};
use crate::records::{
    DiagnosticsMsg, EgmMsg, FaultMsg, LengthMsg, PointMsg, RunMsg, StepEvent, StepMsg, Topic,
};
use mcap::read::Options;

/// One raw message that the window logic consumes.
#[derive(Debug, Clone, PartialEq)]
pub enum RawEvent {
    Egm(EgmMsg),
    Length(LengthMsg),
    Fault(FaultMsg),
    Step(StepMsg),
}

/// What one log file holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogContents {
    pub run: Option<RunMsg>,
    pub points: Vec<PointMsg>,
    /// The raw streams in file order (only when asked for).
    pub raw: Vec<RawEvent>,
    /// Messages per topic.
    pub counts: std::collections::BTreeMap<String, u64>,
    /// The last `/diagnostics` message (fault and sequence counts).
    pub diagnostics: Option<DiagnosticsMsg>,
    /// Why reading stopped early (a file cut off by a crash), if it did.
    pub cut_off: Option<String>,
}

/// Why a log cannot be read at all (a file cut off after its first `/run` message is read
/// up to the cut, not refused).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("not an MCAP file: {0}")]
    NotMcap(#[source] mcap::McapError),
    #[error("bad {topic} message: {source}")]
    BadMessage {
        topic: String,
        #[source]
        source: serde_json::Error,
    },
    #[error(
        "no /run message: not a log of the acquisition daemon, or cut off before its first flush"
    )]
    NoRun,
}

fn parse<T: serde::de::DeserializeOwned>(data: &[u8], topic: &str) -> Result<T, ReadError> {
    serde_json::from_slice(data).map_err(|source| ReadError::BadMessage {
        topic: topic.to_string(),
        source,
    })
}

/// Reads a log from its bytes; `raw` keeps the raw streams for re-deriving.
pub fn read_log(bytes: &[u8], raw: bool) -> Result<LogContents, ReadError> {
    let checked = crate::validate::check(bytes);
    let sound = checked.sound_of(bytes);
    let stream = mcap::MessageStream::new_with_options(
        sound,
        Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
    )
    .map_err(ReadError::NotMcap)?;
    let cut_off = match &checked.problem {
        Some((at, why)) => Some(format!("damaged at byte {at}: {why}; read up to there")),
        None if checked.sound < bytes.len() => Some(format!(
            "cut off at byte {} of {} (inside a record)",
            checked.sound,
            bytes.len()
        )),
        None => None,
    };
    let mut out = LogContents {
        cut_off,
        ..LogContents::default()
    };
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                out.cut_off.get_or_insert_with(|| e.to_string());
                break;
            }
        };
        let topic = m.channel.topic.as_str();
        *out.counts.entry(topic.to_string()).or_default() += 1;
        match Topic::from_name(topic) {
            Some(Topic::Run) if out.run.is_none() => out.run = Some(parse(&m.data, topic)?),
            Some(Topic::Point) => out.points.push(parse(&m.data, topic)?),
            Some(Topic::Diagnostics) => out.diagnostics = Some(parse(&m.data, topic)?),
            Some(Topic::Egm) if raw => out.raw.push(RawEvent::Egm(parse(&m.data, topic)?)),
            Some(Topic::Length) if raw => out.raw.push(RawEvent::Length(parse(&m.data, topic)?)),
            Some(Topic::Fault) if raw => out.raw.push(RawEvent::Fault(parse(&m.data, topic)?)),
            Some(Topic::Step) if raw => out.raw.push(RawEvent::Step(parse(&m.data, topic)?)),
            _ => {}
        }
    }
    if out.run.is_none() {
        return Err(ReadError::NoRun);
    }
    Ok(out)
}

/// The hidden truth a simulated run's log carries ([`crate::records::SIM_TRUTH_METADATA`]),
/// if it carries one that parses. The metadata follow the head's chunk of schemas and
/// channels; chunks are passed over without being decompressed, and the look ends at the
/// first message outside a chunk.
pub fn sim_truth(bytes: &[u8]) -> Option<crate::records::SimTruth> {
    use crate::records::{SIM_TRUTH_KEY, SIM_TRUTH_METADATA};
    let sound = crate::validate::sound_part(bytes);
    let reader =
        mcap::read::LinearReader::new_with_options(sound, Options::IgnoreEndMagic.into()).ok()?;
    use mcap::records::Record;
    let mut head = reader
        .map_while(Result::ok)
        .take_while(|r| !matches!(r, Record::Message { .. } | Record::DataEnd(_)));
    head.find_map(|r| match r {
        Record::Metadata(m) if m.name == SIM_TRUTH_METADATA => m
            .metadata
            .get(SIM_TRUTH_KEY)
            .and_then(|j| serde_json::from_str(j).ok()),
        _ => None,
    })
}

/// The `/run` message of the log read from `source`, reading only as far as it: a prefix of
/// 64 KiB, four times longer each time it is not whole yet, up to the whole file. A daemon
/// restart looks for its plan among every log of its directory; the message is at the head
/// of each, so the look costs about the plans' size, not the logs'. `None`: no whole `/run`
/// message (not a log, or cut off before it).
pub fn read_run(mut source: impl std::io::Read) -> std::io::Result<Option<RunMsg>> {
    use std::io::Read as _;
    let mut bytes = Vec::new();
    let mut want: usize = 64 * 1024;
    loop {
        let more = (want - bytes.len()) as u64;
        (&mut source).take(more).read_to_end(&mut bytes)?;
        let sound = crate::validate::sound_part(&bytes);
        if let Some((run, _)) = run_of(sound) {
            return Ok(Some(run));
        }
        if bytes.len() < want {
            return Ok(None);
        }
        want = want.saturating_mul(4);
    }
}

/// The first message of `topic` in a log's sound bytes.
pub fn first_of<'a>(log: &'a [u8], topic: Topic) -> Option<mcap::Message<'a>> {
    let stream =
        mcap::MessageStream::new_with_options(log, mcap::read::Options::IgnoreEndMagic.into())
            .ok()?;
    // Up to the first bad record: the reader may yield the same error for ever after one.
    stream
        .map_while(Result::ok)
        .find(|m| m.channel.topic == topic.name())
}

/// A log's `/run` record and its log time.
pub fn run_of(log: &[u8]) -> Option<(RunMsg, u64)> {
    let m = first_of(log, Topic::Run)?;
    let run = serde_json::from_slice::<RunMsg>(&m.data).ok()?;
    Some((run, m.log_time))
}

/// Re-derives the points of a log from its raw streams with the window logic the daemon
/// ran (its settings are in the log's `/run` message): (pose index, measurement).
pub fn rederive(log: &LogContents) -> Vec<(usize, Measured)> {
    let Some(run) = &log.run else {
        return Vec::new();
    };
    let mut m = Measurer::new(run.window);
    // The live rule: a window begins only when the pose being measured (the one last
    // commanded) reports done; a stale `done` of an earlier pose is ignored.
    let mut current = run.first_pose;
    let mut pose = None;
    let mut out = Vec::new();
    for ev in &log.raw {
        let now = match ev {
            RawEvent::Step(s) => {
                match s.event {
                    StepEvent::Commanded => current = s.pose_index,
                    StepEvent::Done if s.pose_index == current => {
                        pose = Some(s.pose_index);
                        m.set_target(&s.target_deg);
                        m.begin(s.t_mono_ns);
                    }
                    StepEvent::GivenUp => m.cancel(),
                    StepEvent::Done | StepEvent::Timeout | StepEvent::Failed => {}
                }
                s.t_mono_ns
            }
            RawEvent::Egm(e) => {
                m.push_egm(EgmSample {
                    mono_ns: e.t_mono_ns,
                    seq: e.seq,
                    gap_before: e.gap_before,
                    joints_deg: e.joints_deg.clone(),
                    robot_time_s: e.robot_time_s,
                });
                e.t_mono_ns
            }
            RawEvent::Length(l) => {
                m.push_length(LengthSample {
                    mono_ns: l.sample_mono_ns,
                    value: l.value,
                });
                l.received_mono_ns
            }
            RawEvent::Fault(f) => {
                m.push_fault(f.from_mono_ns, f.to_mono_ns, f.kind.clone());
                f.to_mono_ns
            }
        };
        if let (Some(Outcome::Point(p)), Some(k)) = (m.poll(now), pose) {
            out.push((k, p));
        }
    }
    out
}

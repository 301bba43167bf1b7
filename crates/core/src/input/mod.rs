//! Measurement points for the calibration, and the one seam through which every input
//! format (RobotCali CSV, MCAP logs from the acquisition daemon, ROS 2 bags) delivers them.

mod csv;
pub mod mcap_log;
pub mod ros2_bag;
pub mod tracker_csv;

pub use csv::{CsvFormat, STUCK_SENSOR_MM, parse_csv, parse_csv_with};
pub use ros2_bag::BagTopics;

pub use cablecal_log::records::SimTruth;
use std::path::Path;

pub use cablecal_model::point::{Dataset, Point, Reading, WRIST_RUN_TOLERANCE_DEG};

/// A bad input: names the file, the line and the column where it can.
#[derive(Debug, thiserror::Error)]
#[error("{file}{}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default(), column.as_ref().map(|c| format!(" (column {c})")).unwrap_or_default())]
pub struct InputError {
    pub file: String,
    pub line: Option<usize>,
    pub column: Option<String>,
    pub message: String,
}

impl InputError {
    pub fn file(file: &str, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_string(),
            line: None,
            column: None,
            message: message.into(),
        }
    }
}

/// Loads every input and merges them. `limits_deg` are the robot's joint limits (one per
/// joint). A CSV without a `session` column forms one session per file.
pub fn load_inputs(paths: &[String], limits_deg: &[(f64, f64)]) -> Result<Dataset, InputError> {
    load_inputs_with(paths, limits_deg, false).map(|l| l.data)
}

/// What the inputs gave.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Loaded {
    pub data: Dataset,
    /// For the user: e.g. a log that was cut off.
    pub notes: Vec<String>,
    /// The cable attachment point guess recorded in the first MCAP log that has one, mm.
    pub tool_mm: Option<[f64; 3]>,
    /// The robot file (TOML) each MCAP log says its run planned with: `(path, text)`.
    pub recorded_robots: Vec<(String, String)>,
    /// The hidden truth of a simulated cell, when every input is a log of one and the
    /// same simulated cell (never used in the fit; see `calib::truth`).
    pub sim_truth: Option<SimTruth>,
}

/// As [`load_inputs`]; MCAP logs give their stored points, or with `rederive` points
/// re-derived from their raw streams. Also returns notes for the user (a cut-off file).
pub fn load_inputs_with(
    paths: &[String],
    limits_deg: &[(f64, f64)],
    rederive: bool,
) -> Result<Loaded, InputError> {
    load_inputs_in(
        paths,
        limits_deg,
        rederive,
        CsvFormat::default(),
        &BagTopics::default(),
        None,
    )
}

/// An input read already: its canonical path, its content and the name it was given.
type ReadFile<'a> = (std::path::PathBuf, Option<Fingerprint>, &'a str);

/// Why `path` is not to be read again (the same file, or the same bytes, as one in
/// `read`), or `None` after adding it to `read`.
fn read_before<'a>(read: &mut Vec<ReadFile<'a>>, path: &'a str) -> Option<String> {
    let canonical = std::fs::canonicalize(path).unwrap_or_else(|_| path.into());
    let print = fingerprint(path);
    if read.iter().any(|r| r.0 == canonical) {
        return Some(format!("{path}: given more than once; read once"));
    }
    if let Some(first) = read.iter().find(|r| print.is_some() && r.1 == print) {
        return Some(format!(
            "{path}: the same bytes as {}; read once (a copy would put twins of training points among the test points)",
            first.2
        ));
    }
    read.push((canonical, print, path));
    None
}

/// What identifies a file's content: its length and a hash of its bytes.
pub type Fingerprint = (u64, u64);

/// The [`Fingerprint`] of the file at `path`, if it can be read.
pub fn fingerprint(path: &str) -> Option<Fingerprint> {
    use std::hash::{Hash, Hasher};
    let bytes = std::fs::read(path).ok()?;
    let mut h = std::collections::hash_map::DefaultHasher::new();
    bytes.hash(&mut h);
    Some((bytes.len() as u64, h.finish()))
}

/// Whether the MCAP file at `path` is a ROS 2 bag (`ros2msg` schemas) rather than a log.
fn is_bag(path: &str) -> bool {
    std::fs::read(path).is_ok_and(|b| cablecal_log::ros2::is_ros2_bag(&b))
}

/// As [`load_inputs_with`], reading CSV files in `format` (or, with `mapping`, as tracker
/// exports) and ROS 2 bags from `topics`.
pub fn load_inputs_in(
    paths: &[String],
    limits_deg: &[(f64, f64)],
    rederive: bool,
    format: CsvFormat,
    topics: &BagTopics,
    mapping: Option<&tracker_csv::Mapping>,
) -> Result<Loaded, InputError> {
    let how = HowToRead {
        rederive,
        format,
        topics,
        mapping,
        label_prefix: "file",
    };
    load_inputs_as(paths, limits_deg, &how)
}

/// The input at `path`, the `k`-th of its call (which names the session of a CSV file
/// without a session column), read by its kind: CSV (or a tracker export), ROS 2 bag or log.
fn load_one(
    path: &str,
    k: usize,
    limits_deg: &[(f64, f64)],
    how: &HowToRead<'_>,
) -> Result<Loaded, InputError> {
    let ext = Path::new(path)
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let just = |data| Loaded {
        data,
        notes: Vec::new(),
        tool_mm: None,
        recorded_robots: Vec::new(),
        sim_truth: None,
    };
    match ext.as_str() {
        "csv" => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| InputError::file(path, format!("cannot read: {e}")))?;
            let label = format!("{}{}", how.label_prefix, k + 1);
            Ok(just(match how.mapping {
                Some(m) => tracker_csv::parse_tracker_csv(&text, path, m, limits_deg, &label)?,
                None => parse_csv_with(&text, path, limits_deg, &label, how.format)?,
            }))
        }
        "mcap" | "active" if is_bag(path) => {
            let bytes = std::fs::read(path)
                .map_err(|e| InputError::file(path, format!("cannot read: {e}")))?;
            ros2_bag::load(path, &bytes, how.topics, limits_deg)
        }
        "mcap" | "active" => {
            let log = mcap_log::load(path, how.rederive)?;
            let joints = limits_deg.len();
            if let Some(p) = log.data.points.iter().find(|p| p.q.len() != joints) {
                return Err(InputError::file(
                    path,
                    format!("points have {} joints, the robot {joints}", p.q.len()),
                ));
            }
            Ok(log)
        }
        _ => Err(InputError::file(
            path,
            "unknown input format (expected .csv or .mcap)",
        )),
    }
}

/// How [`load_inputs_as`] reads its inputs.
#[derive(Debug, Clone, Copy)]
pub struct HowToRead<'a> {
    /// MCAP logs: re-derive the points from the raw streams.
    pub rederive: bool,
    pub format: CsvFormat,
    pub topics: &'a BagTopics,
    /// Read CSV files as tracker exports so mapped.
    pub mapping: Option<&'a tracker_csv::Mapping>,
    /// The session label of the k-th CSV file without a session column is this prefix and
    /// k (1-based): `file1`, `file2`, ... for the inputs, and another prefix for a separate
    /// recording, so that its sessions are new unless its rows name a session the inputs
    /// had.
    pub label_prefix: &'a str,
}

/// Loads every input of `paths` as `how` says and merges them.
pub fn load_inputs_as(
    paths: &[String],
    limits_deg: &[(f64, f64)],
    how: &HowToRead<'_>,
) -> Result<Loaded, InputError> {
    let mut all = Dataset::default();
    let mut notes = Vec::new();
    let mut tool_mm = None;
    let mut recorded_robots = Vec::new();
    let mut truths = Vec::new();
    let mut read: Vec<ReadFile<'_>> = Vec::new();
    for (k, path) in paths.iter().enumerate() {
        if let Some(note) = read_before(&mut read, path) {
            notes.push(note);
            continue;
        }
        let mut one = load_one(path, k, limits_deg, how)?;
        notes.append(&mut one.notes);
        tool_mm = tool_mm.or(one.tool_mm);
        recorded_robots.append(&mut one.recorded_robots);
        truths.push(one.sim_truth);
        all.extend(one.data);
    }
    let repeated = all.drop_repeated_points();
    if repeated > 0 {
        notes.push(format!(
            "{repeated} point(s) repeat an earlier one exactly (same joints, length and session); counted once"
        ));
    }
    Ok(Loaded {
        data: all,
        notes,
        tool_mm,
        recorded_robots,
        sim_truth: one_truth(truths),
    })
}

/// The truth all inputs share, if every one has the same.
fn one_truth(truths: Vec<Option<SimTruth>>) -> Option<SimTruth> {
    let first = truths.first()?.clone()?;
    truths
        .iter()
        .all(|t| t.as_ref() == Some(&first))
        .then_some(first)
}

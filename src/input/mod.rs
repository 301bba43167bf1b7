//! Measurement points for the calibration, and the one seam through which every input
//! format (RobotCali CSV today, MCAP logs from the acquisition daemon) delivers them.

mod csv;
pub mod mcap_log;

pub use csv::parse_csv;

use std::path::Path;

/// Wrist angles within this of a run's first point belong to the run, degrees: a little
/// more than one step of a controller that reports angles rounded to 0.1°, so a reading
/// that flickers by one step does not start a group of its own.
pub const WRIST_RUN_TOLERANCE_DEG: f64 = 0.15;

/// One measurement: joint angles and the cable length at one settled pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Joint angles, radians.
    pub q: Vec<f64>,
    /// Measured cable length, mm.
    pub length: f64,
    /// Dense session index into `Dataset::sessions`.
    pub session: usize,
    /// The controller's own flange position (mm), when the input carries it.
    pub xyz: Option<[f64; 3]>,
    /// Dense pose-group index into `Dataset::groups`: points that were recorded around one
    /// pose cluster (grouped validation holds out whole groups).
    pub group: usize,
}

/// Points from one or more inputs, with the sessions they belong to.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    pub points: Vec<Point>,
    /// Label of each session (its id in the input), indexed by `Point::session`.
    pub sessions: Vec<String>,
    /// Label of each pose group, indexed by `Point::group`. Labels are unique over all
    /// inputs (an input's own group ids are prefixed with the input's name).
    pub groups: Vec<String>,
}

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

impl Dataset {
    /// Index of session `label`, adding it if new.
    pub fn session_index(&mut self, label: &str) -> usize {
        if let Some(i) = self.sessions.iter().position(|s| s == label) {
            return i;
        }
        self.sessions.push(label.to_string());
        self.sessions.len() - 1
    }

    /// Index of group `label`, adding it if new.
    pub fn group_index(&mut self, label: &str) -> usize {
        if let Some(i) = self.groups.iter().position(|s| s == label) {
            return i;
        }
        self.groups.push(label.to_string());
        self.groups.len() - 1
    }

    /// Appends the points of `other`, merging sessions and groups that share a label.
    pub fn extend(&mut self, other: Dataset) {
        let sessions: Vec<usize> = other
            .sessions
            .iter()
            .map(|s| self.session_index(s))
            .collect();
        let groups: Vec<usize> = other.groups.iter().map(|g| self.group_index(g)).collect();
        for mut p in other.points {
            p.session = sessions[p.session];
            p.group = groups.get(p.group).copied().unwrap_or(0);
            self.points.push(p);
        }
    }

    /// Keeps only the points at `indices`, renumbering nothing (sessions and groups are
    /// shared).
    pub fn subset(&self, indices: &[usize]) -> Dataset {
        Dataset {
            points: indices.iter().map(|&i| self.points[i].clone()).collect(),
            sessions: self.sessions.clone(),
            groups: self.groups.clone(),
        }
    }

    /// Removes points identical to an earlier one (joints, length, session and x, y, z);
    /// returns how many.
    pub fn drop_repeated_points(&mut self) -> usize {
        let key = |p: &Point| {
            let mut k: Vec<u64> = p.q.iter().map(|v| v.to_bits()).collect();
            k.push(p.length.to_bits());
            k.push(p.session as u64);
            k.extend(p.xyz.iter().flatten().map(|v| v.to_bits()));
            k
        };
        let mut seen = std::collections::HashSet::new();
        let before = self.points.len();
        self.points.retain(|p| seen.insert(key(p)));
        before - self.points.len()
    }

    /// Gives every point a group per run of consecutive points whose last three joints
    /// stay within [`WRIST_RUN_TOLERANCE_DEG`] of the run's first point: how a cable
    /// calibration's poses come when only the first joints move within a wrist cluster, as
    /// in RobotCali. `prefix` keeps the labels apart from other inputs'.
    pub fn group_by_wrist_runs(&mut self, prefix: &str) {
        self.groups.clear();
        let tolerance = WRIST_RUN_TOLERANCE_DEG.to_radians();
        let mut first: Option<Vec<f64>> = None;
        let mut run = 0usize;
        for k in 0..self.points.len() {
            let q = &self.points[k].q;
            let wrist = q[q.len().saturating_sub(3)..].to_vec();
            let same = first.as_ref().is_some_and(|w| {
                w.len() == wrist.len()
                    && w.iter()
                        .zip(&wrist)
                        .all(|(a, b)| (a - b).abs() <= tolerance)
            });
            if !same {
                if first.is_some() {
                    run += 1;
                }
                first = Some(wrist);
            }
            self.points[k].group = self.group_index(&format!("{prefix}:run{run}"));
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
}

/// As [`load_inputs`]; MCAP logs give their stored points, or with `rederive` points
/// re-derived from their raw streams. Also returns notes for the user (a cut-off file).
pub fn load_inputs_with(
    paths: &[String],
    limits_deg: &[(f64, f64)],
    rederive: bool,
) -> Result<Loaded, InputError> {
    let joints = limits_deg.len();
    let mut all = Dataset::default();
    let mut notes = Vec::new();
    let mut tool_mm = None;
    let mut read: Vec<std::path::PathBuf> = Vec::new();
    for (k, path) in paths.iter().enumerate() {
        let canonical = std::fs::canonicalize(path).unwrap_or_else(|_| path.into());
        if read.contains(&canonical) {
            notes.push(format!("{path}: given more than once; read once"));
            continue;
        }
        read.push(canonical);
        let ext = Path::new(path)
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let data = match ext.as_str() {
            "csv" => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| InputError::file(path, format!("cannot read: {e}")))?;
                parse_csv(&text, path, limits_deg, &format!("file{}", k + 1))?
            }
            "mcap" | "active" => {
                let mut log = mcap_log::load(path, rederive)?;
                notes.append(&mut log.notes);
                tool_mm = tool_mm.or(log.tool_mm);
                let data = log.data;
                if let Some(p) = data.points.iter().find(|p| p.q.len() != joints) {
                    return Err(InputError::file(
                        path,
                        format!("points have {} joints, the robot {joints}", p.q.len()),
                    ));
                }
                data
            }
            _ => {
                return Err(InputError::file(
                    path,
                    "unknown input format (expected .csv or .mcap)",
                ));
            }
        };
        all.extend(data);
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
    })
}

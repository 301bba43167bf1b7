//! Measurement points for the calibration, and the one seam through which every input
//! format (RobotCali CSV today, MCAP logs from the acquisition daemon) delivers them.

mod csv;
pub mod mcap_log;

pub use csv::parse_csv;

use std::path::Path;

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
}

/// Points from one or more inputs, with the sessions they belong to.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    pub points: Vec<Point>,
    /// Label of each session (its id in the input), indexed by `Point::session`.
    pub sessions: Vec<String>,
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

    /// Appends the points of `other`, merging sessions that share a label.
    pub fn extend(&mut self, other: Dataset) {
        let map: Vec<usize> = other
            .sessions
            .iter()
            .map(|s| self.session_index(s))
            .collect();
        for mut p in other.points {
            p.session = map[p.session];
            self.points.push(p);
        }
    }

    /// Keeps only the points at `indices`, renumbering nothing (sessions are shared).
    pub fn subset(&self, indices: &[usize]) -> Dataset {
        Dataset {
            points: indices.iter().map(|&i| self.points[i].clone()).collect(),
            sessions: self.sessions.clone(),
        }
    }
}

/// Loads every input and merges them. `joints` is the robot's joint count. A CSV without a
/// `session` column forms one session per file.
pub fn load_inputs(paths: &[String], joints: usize) -> Result<Dataset, InputError> {
    load_inputs_with(paths, joints, false).map(|l| l.data)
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
    joints: usize,
    rederive: bool,
) -> Result<Loaded, InputError> {
    let mut all = Dataset::default();
    let mut notes = Vec::new();
    let mut tool_mm = None;
    for (k, path) in paths.iter().enumerate() {
        let ext = Path::new(path)
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let data = match ext.as_str() {
            "csv" => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| InputError::file(path, format!("cannot read: {e}")))?;
                parse_csv(&text, path, joints, &format!("file{}", k + 1))?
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
    Ok(Loaded {
        data: all,
        notes,
        tool_mm,
    })
}

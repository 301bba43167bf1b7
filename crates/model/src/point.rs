//! Measurement points, the datasets they come in, and their sessions and pose groups: the
//! data every input format delivers and every calibration consumes.

/// Wrist angles within this of a run's first point belong to the run, degrees: a little
/// more than one step of a controller that reports angles rounded to 0.1°, so a reading
/// that flickers by one step does not start a group of its own.
pub const WRIST_RUN_TOLERANCE_DEG: f64 = 0.15;

/// One measurement: joint angles and what was measured at one settled pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Joint angles, radians.
    pub q: Vec<f64>,
    /// What was measured.
    pub reading: Reading,
    /// Dense session index into `Dataset::sessions`.
    pub session: usize,
    /// The controller's own flange position (mm), when the input carries it.
    pub xyz: Option<[f64; 3]>,
    /// Dense pose-group index into `Dataset::groups`: points that were recorded around one
    /// pose cluster (grouped validation holds out whole groups).
    pub group: usize,
}

/// What was measured at a point: one per measurement kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// A cable's length from its anchor to the flange, mm.
    Length(f64),
    /// An external tracker's reading of a target on the flange (point and pose
    /// calibrations).
    Target(Target),
}

/// What one reading of a kind is: a length, a position, or a position and a turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadingKind {
    /// A distance (mm) from a fixed point to a point on the flange.
    Length,
    /// A target's position (mm) in an instrument's frame.
    Position,
    /// A target's position and orientation in an instrument's frame.
    PositionAndTurn,
}

impl ReadingKind {
    /// Whether readings of this kind can feed a kind that reads `wanted`: its own, or a
    /// position taken from a position and a turn.
    pub fn feeds(self, wanted: ReadingKind) -> bool {
        self == wanted || (self, wanted) == (ReadingKind::PositionAndTurn, ReadingKind::Position)
    }
}

impl Point {
    /// The measured cable length, mm, if the reading is one.
    pub fn length(&self) -> Option<f64> {
        match self.reading {
            Reading::Length(mm) => Some(mm),
            Reading::Target(_) => None,
        }
    }

    /// The tracker's reading of the target, if the reading is one.
    pub fn target(&self) -> Option<&Target> {
        match &self.reading {
            Reading::Length(_) => None,
            Reading::Target(t) => Some(t),
        }
    }
}

/// A tracker's reading of a target fixed to the flange, in the tracker's own frame (a
/// setup: one placement of the tracker is one session).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Position, mm.
    pub position: [f64; 3],
    /// Orientation as a rotation matrix (rows), when the tracker measures it.
    pub rotation: Option<[[f64; 3]; 3]>,
    /// The reading's own position standard deviation, mm, when the file gives one.
    pub sigma_mm: Option<f64>,
    /// The reading's own orientation standard deviation, degrees, when the file gives one.
    pub sigma_deg: Option<f64>,
}

/// Distinct labels in order of first appearance, each found by its index and its index by
/// it in constant time (an input of 100k rows with a group each stays linear). Reads as a
/// slice of the labels.
#[derive(Debug, Clone, Default)]
pub struct Labels {
    names: Vec<String>,
    index: std::collections::HashMap<String, usize>,
}

impl Labels {
    /// Index of `label`, adding it at the end if new.
    pub fn index_of(&mut self, label: &str) -> usize {
        if let Some(&i) = self.index.get(label) {
            return i;
        }
        self.names.push(label.to_string());
        self.index.insert(label.to_string(), self.names.len() - 1);
        self.names.len() - 1
    }

    /// Index of `label`, if present.
    pub fn find(&self, label: &str) -> Option<usize> {
        self.index.get(label).copied()
    }

    /// Removes every label.
    pub fn clear(&mut self) {
        self.names.clear();
        self.index.clear();
    }
}

impl std::ops::Deref for Labels {
    type Target = [String];
    fn deref(&self) -> &[String] {
        &self.names
    }
}

impl PartialEq for Labels {
    fn eq(&self, other: &Labels) -> bool {
        self.names == other.names
    }
}

impl PartialEq<Vec<String>> for Labels {
    fn eq(&self, other: &Vec<String>) -> bool {
        &self.names == other
    }
}

impl<S: Into<String>> FromIterator<S> for Labels {
    /// Labels in order, each at its place; a repeated one is found at its first place.
    fn from_iter<I: IntoIterator<Item = S>>(iter: I) -> Labels {
        Labels::from(iter.into_iter().map(Into::into).collect::<Vec<String>>())
    }
}

impl From<Vec<String>> for Labels {
    /// The labels at their places; a repeated one is found at its first place.
    fn from(names: Vec<String>) -> Labels {
        let mut index = std::collections::HashMap::with_capacity(names.len());
        for (i, n) in names.iter().enumerate() {
            index.entry(n.clone()).or_insert(i);
        }
        Labels { names, index }
    }
}

/// Points from one or more inputs, with the sessions they belong to.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    pub points: Vec<Point>,
    /// Label of each session (its id in the input), indexed by `Point::session`.
    pub sessions: Labels,
    /// Label of each pose group, indexed by `Point::group`. Labels are unique over all
    /// inputs (an input's own group ids are prefixed with the input's name).
    pub groups: Labels,
    /// The recording (input file) of each session, indexed like `sessions`: a session
    /// belongs to the first input it appears in. Empty, or shorter than `sessions`: the
    /// sessions not listed belong to recording 0.
    pub recordings: Vec<usize>,
}

impl Dataset {
    /// Index of session `label`, adding it if new.
    pub fn session_index(&mut self, label: &str) -> usize {
        self.sessions.index_of(label)
    }

    /// Index of group `label`, adding it if new.
    pub fn group_index(&mut self, label: &str) -> usize {
        self.groups.index_of(label)
    }

    /// The recording of session `s` (see `recordings`).
    pub fn recording_of(&self, s: usize) -> usize {
        self.recordings.get(s).copied().unwrap_or(0)
    }

    /// The recording of every session.
    pub fn session_recordings(&self) -> Vec<usize> {
        (0..self.sessions.len())
            .map(|s| self.recording_of(s))
            .collect()
    }

    /// How many recordings the sessions come from (at least 1).
    pub fn recording_count(&self) -> usize {
        self.session_recordings()
            .into_iter()
            .max()
            .map_or(1, |m| m + 1)
    }

    /// Appends the points of `other`, merging sessions and groups that share a label. The
    /// sessions `other` adds belong to recordings after those already here (a session both
    /// have stays in its recording).
    pub fn extend(&mut self, other: Dataset) {
        let base = if self.sessions.is_empty() {
            0
        } else {
            self.recording_count()
        };
        let mut recordings = self.session_recordings();
        let sessions: Vec<usize> = other
            .sessions
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let i = self.session_index(s);
                if i == recordings.len() {
                    recordings.push(base + other.recording_of(k));
                }
                i
            })
            .collect();
        self.recordings = recordings;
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
            recordings: self.recordings.clone(),
        }
    }

    /// Removes points identical to an earlier one (joints, length, session and x, y, z);
    /// returns how many.
    pub fn drop_repeated_points(&mut self) -> usize {
        let key = |p: &Point| {
            let mut k: Vec<u64> = p.q.iter().map(|v| v.to_bits()).collect();
            k.push(p.session as u64);
            k.extend(p.xyz.iter().flatten().map(|v| v.to_bits()));
            match &p.reading {
                Reading::Length(mm) => k.push(mm.to_bits()),
                Reading::Target(t) => {
                    k.extend(t.position.iter().map(|v| v.to_bits()));
                    k.extend(t.rotation.iter().flatten().flatten().map(|v| v.to_bits()));
                }
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_keep_their_order_and_are_found_by_name() {
        let mut labels = Labels::default();
        for k in 0..50_000 {
            assert_eq!(labels.index_of(&format!("g{k}")), k);
        }
        assert_eq!(labels.index_of("g17"), 17);
        assert_eq!(labels.find("g49999"), Some(49_999));
        assert_eq!(labels.find("nope"), None);
        assert_eq!(labels.len(), 50_000);
        assert_eq!(labels[3], "g3");
        // Built from a list, every label keeps its place; a repeated one is found first.
        let listed = Labels::from(vec!["a".to_string(), "b".into(), "a".into()]);
        assert_eq!(listed.len(), 3);
        assert_eq!(listed.find("a"), Some(0));
        labels.clear();
        assert!(labels.is_empty() && labels.find("g1").is_none());
    }
}

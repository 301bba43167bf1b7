//! How the model selection holds training points out: folds that ask the fit to
//! extrapolate, as a calibration is used, for every kind of input.
//!
//! In order of strength:
//! 1. **Recordings.** Where the training points come from two or more sessions (files,
//!    daemon sessions, tracker placements) of a useful size, each is left out in turn:
//!    the nearest thing to using the calibration on another day.
//! 2. **Pose groups.** Where the input has natural groups of several poses each (RobotCali
//!    wrist blocks, a daemon plan's groups, a tracker's goal positions) and at most ten
//!    of them, each is left out in turn.
//! 3. **Workspace regions.** With more groups, the groups are clustered into
//!    [`REGIONS`] regions of the workspace (see [`super::regions`]); without usable groups
//!    (random poses: one pose a group) the poses themselves are. A held-out region is a
//!    part of the workspace no training pose was near.

use super::regions::{pose_features, regions_of_units, renumber};
use super::split::{Fold, Split, folds};
use cablecal_model::kinematics::Link;
use cablecal_model::point::Dataset;

/// How many workspace regions the selection forms.
pub const REGIONS: usize = 5;

/// Most recordings, or pose groups, left out one at a time.
const MAX_LEFT_OUT: usize = 10;

/// The smallest share of the training points (and count) a session must hold to be left
/// out as a recording of its own; smaller ones stay in every fold's training points.
const RECORDING_SHARE: f64 = 0.05;
const RECORDING_POINTS: usize = 12;

/// What the held-out folds are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FoldKind {
    Recordings,
    Groups,
    Regions,
}

impl FoldKind {
    /// The JSON name.
    pub fn name(self) -> &'static str {
        match self {
            FoldKind::Recordings => "recordings",
            FoldKind::Groups => "groups",
            FoldKind::Regions => "regions",
        }
    }
}

/// The inner folds of a training set and what they are.
#[derive(Debug, Clone, PartialEq)]
pub struct InnerPlan {
    pub folds: Vec<Fold>,
    pub kind: FoldKind,
    /// In words, with the fold sizes.
    pub criterion: String,
}

impl InnerPlan {
    /// The held-out points of every fold.
    pub fn fold_sizes(&self) -> Vec<usize> {
        self.folds.iter().map(|f| f.test.len()).collect()
    }
}

/// The inner folds of `train` (see the module doc); `None` when it has too few points to
/// be divided. `links` are the nominal robot's, for the regions' flange positions.
pub fn plan(links: &[Link], train: &Dataset, seed: u64) -> Option<InnerPlan> {
    let n = train.points.len();
    if n < 2 * REGIONS {
        return None;
    }
    if let Some(p) = by_recordings(train) {
        return Some(p);
    }
    let groups: Vec<usize> = train.points.iter().map(|p| p.group).collect();
    let distinct = count_distinct(&groups);
    let singles = points_in_single_groups(&groups);
    let has_groups = distinct >= 3 && 2 * singles <= n;
    if has_groups && distinct <= MAX_LEFT_OUT {
        let folds = folds(Split::Blocks, &groups, 0.8, seed, 1).ok()?;
        let criterion =
            format!("leave-one-group-out over the {distinct} pose groups of the training points");
        return Some(finish(folds, FoldKind::Groups, criterion));
    }
    let (region, whole_groups) = regions(links, train, REGIONS, seed);
    let what = if whole_groups {
        format!("of whole pose groups ({distinct} groups)")
    } else {
        format!("of single poses (the {distinct} pose groups are too small to hold out)")
    };
    let k = count_distinct(&region);
    let folds = folds(Split::Blocks, &region, 0.8, seed, 1).ok()?;
    let criterion = format!(
        "{k} workspace regions {what}, clustered by flange position and joint configuration"
    );
    Some(finish(folds, FoldKind::Regions, criterion))
}

/// The workspace region of every point of `data`: `k` regions of whole pose groups, or of
/// single poses where most points are the only one of their group.
pub fn region_labels(links: &[Link], data: &Dataset, k: usize, seed: u64) -> Vec<usize> {
    regions(links, data, k, seed).0
}

/// [`region_labels`], and whether the regions are made of whole pose groups: where there
/// are at least `k` groups and most points share their group with others.
fn regions(links: &[Link], data: &Dataset, k: usize, seed: u64) -> (Vec<usize>, bool) {
    let groups: Vec<usize> = data.points.iter().map(|p| p.group).collect();
    let n = groups.len();
    let whole = count_distinct(&groups) >= k && 2 * points_in_single_groups(&groups) <= n;
    let unit = if whole {
        renumber(&groups)
    } else {
        (0..n).collect()
    };
    let labels = regions_of_units(&pose_features(links, &data.points), &unit, k, seed);
    (labels, whole)
}

/// Leave-one-recording-out when two or more sessions are large enough.
fn by_recordings(train: &Dataset) -> Option<InnerPlan> {
    let n = train.points.len();
    let sessions: Vec<usize> = train.points.iter().map(|p| p.session).collect();
    let mut counts = vec![0usize; sessions.iter().max().map_or(0, |m| m + 1)];
    for &s in &sessions {
        counts[s] += 1;
    }
    let large = |c: usize| c >= RECORDING_POINTS && c as f64 >= RECORDING_SHARE * n as f64;
    let held: Vec<usize> = (0..counts.len()).filter(|&s| large(counts[s])).collect();
    if held.len() < 2 || held.len() > MAX_LEFT_OUT {
        return None;
    }
    let folds: Vec<Fold> = held
        .iter()
        .map(|&s| {
            let (test, train): (Vec<usize>, Vec<usize>) = (0..n).partition(|&i| sessions[i] == s);
            Fold {
                train,
                test,
                seed: None,
            }
        })
        .collect();
    let criterion = format!(
        "leave-one-recording-out over the {} sessions of the training points",
        held.len()
    );
    Some(finish(folds, FoldKind::Recordings, criterion))
}

/// The plan, its criterion followed by the fold sizes.
fn finish(folds: Vec<Fold>, kind: FoldKind, criterion: String) -> InnerPlan {
    let sizes: Vec<String> = folds.iter().map(|f| f.test.len().to_string()).collect();
    InnerPlan {
        criterion: format!(
            "{criterion}; held-out points per fold: {}",
            sizes.join(", ")
        ),
        folds,
        kind,
    }
}

fn count_distinct(v: &[usize]) -> usize {
    let mut s = v.to_vec();
    s.sort_unstable();
    s.dedup();
    s.len()
}

/// How many points are the only one of their group.
fn points_in_single_groups(groups: &[usize]) -> usize {
    let mut counts = vec![0usize; groups.iter().max().map_or(0, |m| m + 1)];
    for &g in groups {
        counts[g] += 1;
    }
    groups.iter().filter(|&&g| counts[g] == 1).count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::point::{Point, Reading};

    fn point(q0: f64, session: usize, group: usize) -> Point {
        Point {
            q: vec![q0, 0.3 * q0.sin(), -0.5, 0.1, 0.2, 0.0],
            reading: Reading::Length(0.0),
            session,
            xyz: None,
            group,
        }
    }

    fn links() -> Vec<Link> {
        (0..6)
            .map(|i| Link::of_degrees(90.0, 100.0 + i as f64, 50.0, 0.0, 0.0))
            .collect()
    }

    fn dataset(points: Vec<Point>) -> Dataset {
        Dataset {
            points,
            ..Dataset::default()
        }
    }

    #[test]
    fn random_poses_are_held_out_by_region_never_one_pose_a_group() {
        let d = dataset((0..200).map(|i| point(i as f64 * 0.01, 0, i)).collect());
        let p = plan(&links(), &d, 3).unwrap();
        assert_eq!(p.kind, FoldKind::Regions);
        assert_eq!(p.folds.len(), REGIONS);
        assert!(p.criterion.contains("single poses"), "{}", p.criterion);
        // A region is a stretch of the workspace: its q1 values form an interval that
        // no training point falls inside.
        for f in &p.folds {
            let q = |i: &usize| d.points[*i].q[0];
            let lo = f.test.iter().map(q).fold(f64::INFINITY, f64::min);
            let hi = f.test.iter().map(q).fold(f64::NEG_INFINITY, f64::max);
            assert!(f.train.iter().all(|i| q(i) < lo || q(i) > hi), "{lo}..{hi}");
        }
    }

    #[test]
    fn recordings_come_first_then_small_group_counts_then_regions() {
        let two = dataset(
            (0..100)
                .map(|i| point(i as f64 * 0.01, i / 50, i / 10))
                .collect(),
        );
        let p = plan(&links(), &two, 0).unwrap();
        assert_eq!(p.kind, FoldKind::Recordings);
        assert_eq!(p.fold_sizes(), vec![50, 50]);
        let eight = dataset((0..80).map(|i| point(i as f64 * 0.01, 0, i / 10)).collect());
        let p = plan(&links(), &eight, 0).unwrap();
        assert_eq!((p.kind, p.folds.len()), (FoldKind::Groups, 8));
        let many = dataset(
            (0..300)
                .map(|i| point(i as f64 * 0.01, 0, i / 10))
                .collect(),
        );
        let p = plan(&links(), &many, 0).unwrap();
        assert_eq!(p.kind, FoldKind::Regions);
        assert!(
            p.criterion.contains("whole pose groups (30 groups)"),
            "{}",
            p.criterion
        );
        for f in &p.folds {
            for &i in &f.test {
                let g = many.points[i].group;
                assert!(f.train.iter().all(|&t| many.points[t].group != g));
            }
        }
        assert!(p.criterion.contains("held-out points per fold"));
    }
}

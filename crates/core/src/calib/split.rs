//! Train/test splits of a dataset: seeded random, sequential (file order), k-fold, whole
//! pose groups (leave-one-group-out or K folds of groups), none.

use super::ParseError;
use cablecal_model::rng::Rng;

/// How points are divided into training and test sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Split {
    Random,
    Sequential,
    KFold(usize),
    /// Leave-one-group-out: one fold per pose group.
    Blocks,
    /// K folds of whole pose groups.
    Groups(usize),
    /// K folds of consecutive pose groups: the recording, in order of first appearance of
    /// its groups, cut into K runs of about equal point counts. A run holds out a part of
    /// the workspace recorded apart from the rest, as a later recording would be.
    Runs(usize),
    /// Leave-one-session-out: one fold per session (a file, a daemon session, a tracker
    /// placement), the nearest a split comes to a calibration used on another day.
    Sessions,
    /// K workspace regions (pose groups, or single poses where the groups hold one pose
    /// each, clustered by flange position and joint configuration), one fold each.
    Regions(usize),
    None,
}

/// A split that the data cannot be divided by.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplitError {
    #[error("kfold:{k} needs at least {k} points, the input has {points}")]
    TooFewPoints { k: usize, points: usize },
    #[error("sessions needs at least 2 sessions (recordings), the input has {0}")]
    TooFewSessions(usize),
    #[error("{split} needs at least {need} pose groups, the input has {groups}")]
    TooFewGroups {
        split: String,
        need: usize,
        groups: usize,
    },
}

impl Split {
    /// Parses `random`, `sequential`, `kfold:K`, `blocks`, `groups:K`, `runs:K` or `none`.
    pub fn parse(s: &str) -> Result<Split, ParseError> {
        match s {
            "random" => Ok(Split::Random),
            "sequential" => Ok(Split::Sequential),
            "blocks" => Ok(Split::Blocks),
            "sessions" => Ok(Split::Sessions),
            "none" => Ok(Split::None),
            _ => {
                let (kind, k) = s.split_once(':').ok_or_else(|| {
                    format!(
                        "unknown split {s:?} (random, sequential, kfold:K, blocks, groups:K, runs:K, regions:K, sessions, none)"
                    )
                })?;
                let make: fn(usize) -> Split = match kind {
                    "kfold" => Split::KFold,
                    "groups" => Split::Groups,
                    "runs" => Split::Runs,
                    "regions" => Split::Regions,
                    _ => {
                        return Err(format!(
                            "unknown split {s:?} (kfold:K, groups:K, runs:K or regions:K)"
                        )
                        .into());
                    }
                };
                match k.parse::<usize>() {
                    Ok(k) if k >= 2 => Ok(make(k)),
                    _ => Err(format!("{kind} needs an integer K >= 2, got {k:?}").into()),
                }
            }
        }
    }

    /// The name `parse` reads.
    pub fn name(self) -> String {
        match self {
            Split::Random => "random".into(),
            Split::Sequential => "sequential".into(),
            Split::KFold(k) => format!("kfold:{k}"),
            Split::Blocks => "blocks".into(),
            Split::Groups(k) => format!("groups:{k}"),
            Split::Runs(k) => format!("runs:{k}"),
            Split::Sessions => "sessions".into(),
            Split::Regions(k) => format!("regions:{k}"),
            Split::None => "none".into(),
        }
    }

    /// Whether the split holds out whole pose groups (or sessions, or regions).
    pub fn is_grouped(self) -> bool {
        matches!(
            self,
            Split::Blocks | Split::Groups(_) | Split::Runs(_) | Split::Sessions | Split::Regions(_)
        )
    }
}

/// Indices of one training set and its test set.
#[derive(Debug, Clone, PartialEq)]
pub struct Fold {
    pub train: Vec<usize>,
    pub test: Vec<usize>,
    /// Seed of a random split (for the report), if any.
    pub seed: Option<u64>,
}

/// The folds of a split over points whose pose groups are `groups` (a dense index per
/// point; for `sessions` and `regions:K` the session or region of every point, each
/// of which becomes one fold). Random splits give `repeats` folds with seeds `seed, seed + 1, ...`; k-fold
/// gives K folds of one seeded shuffle; blocks one fold per group in order of first
/// appearance; groups:K K folds of whole groups (a seeded shuffle of the groups, each put
/// in the fold with the fewest points so far); the others one fold.
pub fn folds(
    split: Split,
    groups: &[usize],
    fraction: f64,
    seed: u64,
    repeats: usize,
) -> Result<Vec<Fold>, SplitError> {
    let n = groups.len();
    let group_list = distinct(groups);
    let need_groups = |need: usize| {
        if group_list.len() < need {
            Err(SplitError::TooFewGroups {
                split: split.name(),
                need,
                groups: group_list.len(),
            })
        } else {
            Ok(())
        }
    };
    match split {
        Split::KFold(k) if k > n => return Err(SplitError::TooFewPoints { k, points: n }),
        Split::Sessions if group_list.len() < 2 => {
            return Err(SplitError::TooFewSessions(group_list.len()));
        }
        Split::Blocks | Split::Regions(_) => need_groups(2)?,
        Split::Groups(k) | Split::Runs(k) => need_groups(k)?,
        _ => {}
    }
    Ok(match split {
        Split::Blocks | Split::Sessions | Split::Regions(_) => group_list
            .iter()
            .map(|&g| fold_of(groups, |h| h == g, None))
            .collect(),
        Split::Groups(k) => {
            let assigned = assign_groups(groups, &group_list, k, seed);
            (0..k)
                .map(|f| fold_of(groups, |h| assigned[h] == f, Some(seed)))
                .collect()
        }
        Split::Runs(k) => {
            let assigned = assign_runs(groups, &group_list, k);
            (0..k)
                .map(|f| fold_of(groups, |h| assigned[h] == f, None))
                .collect()
        }
        _ => point_folds(split, n, fraction, seed, repeats),
    })
}

/// Fold of each group (indexed by group value) for `runs:K`: the groups in order of first
/// appearance, the run of each one set by the share of points before it, so the K runs
/// are consecutive and about equally large (every run gets at least one group).
fn assign_runs(groups: &[usize], list: &[usize], k: usize) -> Vec<usize> {
    let size = |g: usize| groups.iter().filter(|&&h| h == g).count();
    let mut fold_of_group = vec![0; list.iter().max().map_or(0, |m| m + 1)];
    let n = groups.len().max(1);
    let (mut before, mut last) = (0, 0);
    for (i, &g) in list.iter().enumerate() {
        let by_points = before * k / n;
        // No run is skipped, and enough groups are left for the runs still to come.
        let latest = k - (list.len() - i).min(k);
        let f = by_points.min(last + 1).max(latest).min(k - 1);
        fold_of_group[g] = f;
        last = f;
        before += size(g);
    }
    fold_of_group
}

/// The distinct values of `groups` in order of first appearance.
fn distinct(groups: &[usize]) -> Vec<usize> {
    let mut seen = Vec::new();
    for &g in groups {
        if !seen.contains(&g) {
            seen.push(g);
        }
    }
    seen
}

/// The fold whose test set is the points whose group passes `test`.
fn fold_of(groups: &[usize], test: impl Fn(usize) -> bool, seed: Option<u64>) -> Fold {
    let (test, train): (Vec<usize>, Vec<usize>) = (0..groups.len()).partition(|&i| test(groups[i]));
    Fold { train, test, seed }
}

/// Fold of each group (indexed by group value): a seeded shuffle of the groups, each put
/// in the fold with the fewest points so far.
fn assign_groups(groups: &[usize], list: &[usize], k: usize, seed: u64) -> Vec<usize> {
    let mut order = list.to_vec();
    Rng::new(seed).shuffle(&mut order);
    let size = |g: usize| groups.iter().filter(|&&h| h == g).count();
    let mut fold_of_group = vec![0; list.iter().max().map_or(0, |m| m + 1)];
    let mut load = vec![0usize; k];
    for g in order {
        let f = (0..k).min_by_key(|&f| (load[f], f)).unwrap_or(0);
        fold_of_group[g] = f;
        load[f] += size(g);
    }
    fold_of_group
}

/// The folds of the splits that do not look at groups.
fn point_folds(split: Split, n: usize, fraction: f64, seed: u64, repeats: usize) -> Vec<Fold> {
    let n_train = ((n as f64) * fraction).round().clamp(1.0, n as f64) as usize;
    match split {
        Split::None => vec![Fold {
            train: (0..n).collect(),
            test: Vec::new(),
            seed: None,
        }],
        Split::Sequential => vec![Fold {
            train: (0..n_train).collect(),
            test: (n_train..n).collect(),
            seed: None,
        }],
        Split::Random => (0..repeats.max(1) as u64)
            .map(|r| {
                let mut idx: Vec<usize> = (0..n).collect();
                Rng::new(seed + r).shuffle(&mut idx);
                let mut train = idx[..n_train].to_vec();
                let mut test = idx[n_train..].to_vec();
                train.sort_unstable();
                test.sort_unstable();
                Fold {
                    train,
                    test,
                    seed: Some(seed + r),
                }
            })
            .collect(),
        Split::KFold(k) => {
            let mut idx: Vec<usize> = (0..n).collect();
            Rng::new(seed).shuffle(&mut idx);
            (0..k)
                .map(|f| {
                    let (mut train, mut test): (Vec<usize>, Vec<usize>) =
                        (0..n).partition(|&i| i % k != f);
                    train = train.iter().map(|&i| idx[i]).collect();
                    test = test.iter().map(|&i| idx[i]).collect();
                    train.sort_unstable();
                    test.sort_unstable();
                    Fold {
                        train,
                        test,
                        seed: Some(seed),
                    }
                })
                .collect()
        }
        Split::Blocks | Split::Groups(_) | Split::Runs(_) | Split::Sessions | Split::Regions(_) => {
            unreachable!("grouped splits are made by folds()")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_split_is_seeded_disjoint_and_complete() {
        let g = vec![0; 120];
        let a = folds(Split::Random, &g, 0.8, 42, 3).unwrap();
        assert_eq!(a.len(), 3);
        assert_eq!(a, folds(Split::Random, &g, 0.8, 42, 3).unwrap());
        for f in &a {
            assert_eq!((f.train.len(), f.test.len()), (96, 24));
            let mut all: Vec<usize> = f.train.iter().chain(&f.test).copied().collect();
            all.sort_unstable();
            assert_eq!(all, (0..120).collect::<Vec<_>>());
        }
        assert_ne!(a[0].test, a[1].test);
    }

    #[test]
    fn kfold_tests_every_point_once() {
        let f = folds(Split::KFold(5), &[0; 23], 0.8, 1, 1).unwrap();
        let mut tested: Vec<usize> = f.iter().flat_map(|f| f.test.clone()).collect();
        tested.sort_unstable();
        assert_eq!(tested, (0..23).collect::<Vec<_>>());
    }

    #[test]
    fn parses_names() {
        assert_eq!(Split::parse("kfold:5"), Ok(Split::KFold(5)));
        assert!(Split::parse("kfold:1").is_err());
        assert!(Split::parse("shuffle").is_err());
        let s = folds(Split::Sequential, &[0; 10], 0.8, 0, 1).unwrap();
        assert_eq!(s[0].test, vec![8, 9]);
        assert_eq!(Split::parse("blocks"), Ok(Split::Blocks));
        assert_eq!(Split::parse("groups:3"), Ok(Split::Groups(3)));
        assert!(Split::parse("groups:1").is_err());
        assert_eq!(Split::Groups(4).name(), "groups:4");
    }

    #[test]
    fn blocks_hold_out_each_group_once() {
        let groups = [0, 0, 1, 1, 1, 2, 0];
        let f = folds(Split::Blocks, &groups, 0.8, 0, 1).unwrap();
        assert_eq!(f.len(), 3);
        assert_eq!(f[0].test, vec![0, 1, 6]);
        assert_eq!(f[1].test, vec![2, 3, 4]);
        assert_eq!(f[2].train, vec![0, 1, 2, 3, 4, 6]);
    }

    #[test]
    fn group_folds_keep_groups_whole_and_balance_points() {
        let groups: Vec<usize> = (0..60).map(|i| i / 5).collect();
        let f = folds(Split::Groups(3), &groups, 0.8, 9, 1).unwrap();
        assert_eq!(f.len(), 3);
        let mut tested: Vec<usize> = f.iter().flat_map(|f| f.test.clone()).collect();
        tested.sort_unstable();
        assert_eq!(tested, (0..60).collect::<Vec<_>>());
        for fold in &f {
            assert_eq!(fold.test.len(), 20);
            for &i in &fold.test {
                assert!(fold.train.iter().all(|&t| groups[t] != groups[i]));
            }
        }
    }

    #[test]
    fn runs_are_consecutive_groups_of_about_equal_size() {
        let groups: Vec<usize> = (0..60).map(|i| i / 5).collect();
        let f = folds(Split::Runs(3), &groups, 0.8, 9, 1).unwrap();
        assert_eq!(f.len(), 3);
        assert_eq!(f[0].test, (0..20).collect::<Vec<_>>());
        assert_eq!(f[1].test, (20..40).collect::<Vec<_>>());
        assert_eq!(f[2].train, (0..40).collect::<Vec<_>>());
        // Uneven groups: every run still gets one, and the order is kept.
        let groups = [0, 0, 0, 0, 0, 0, 0, 1, 2];
        let f = folds(Split::Runs(3), &groups, 0.8, 0, 1).unwrap();
        assert_eq!(f[0].test, vec![0, 1, 2, 3, 4, 5, 6]);
        assert_eq!(f[1].test, vec![7]);
        assert_eq!(f[2].test, vec![8]);
        assert_eq!(Split::parse("runs:5"), Ok(Split::Runs(5)));
        assert_eq!(Split::Runs(5).name(), "runs:5");
        assert!(folds(Split::Runs(4), &[0, 1, 2], 0.8, 0, 1).is_err());
        // A large group in the middle does not leave a run empty.
        let mut groups: Vec<usize> = (0..5).collect();
        groups.extend([5; 100]);
        groups.extend([6, 7]);
        let f = folds(Split::Runs(5), &groups, 0.8, 0, 1).unwrap();
        assert!(f.iter().all(|f| !f.test.is_empty()), "{f:?}");
    }

    #[test]
    fn one_session_cannot_be_left_out() {
        let e = folds(Split::Sessions, &[0, 0, 0], 0.8, 0, 1).unwrap_err();
        assert_eq!(e, SplitError::TooFewSessions(1));
        let f = folds(Split::Sessions, &[0, 1, 0, 1], 0.8, 0, 1).unwrap();
        assert_eq!(f[0].test, vec![0, 2]);
        assert_eq!(Split::parse("sessions"), Ok(Split::Sessions));
        assert_eq!(Split::parse("regions:4"), Ok(Split::Regions(4)));
        assert_eq!(Split::Regions(4).name(), "regions:4");
    }

    #[test]
    fn too_many_folds_are_refused() {
        assert_eq!(
            folds(Split::KFold(11), &[0; 10], 0.8, 0, 1),
            Err(SplitError::TooFewPoints { k: 11, points: 10 })
        );
        let e = folds(Split::Groups(3), &[0, 0, 1], 0.8, 0, 1).unwrap_err();
        assert!(
            e.to_string()
                .contains("groups:3 needs at least 3 pose groups"),
            "{e}"
        );
        assert!(folds(Split::Blocks, &[4, 4], 0.8, 0, 1).is_err());
    }
}

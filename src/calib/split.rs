//! Train/test splits of a dataset: seeded random, sequential (file order), k-fold, none.

use super::rng::Rng;

/// How points are divided into training and test sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Split {
    Random,
    Sequential,
    KFold(usize),
    None,
}

impl Split {
    /// Parses `random`, `sequential`, `kfold:K` or `none`.
    pub fn parse(s: &str) -> Result<Split, String> {
        match s {
            "random" => Ok(Split::Random),
            "sequential" => Ok(Split::Sequential),
            "none" => Ok(Split::None),
            _ => {
                let k = s.strip_prefix("kfold:").ok_or_else(|| {
                    format!("unknown split {s:?} (random, sequential, kfold:K, none)")
                })?;
                match k.parse::<usize>() {
                    Ok(k) if k >= 2 => Ok(Split::KFold(k)),
                    _ => Err(format!("kfold needs an integer K >= 2, got {k:?}")),
                }
            }
        }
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

/// The folds of a split over `n` points. Random splits give `repeats` folds with seeds
/// `seed, seed + 1, ...`; k-fold gives K folds of one seeded shuffle; the others one fold.
pub fn folds(split: Split, n: usize, fraction: f64, seed: u64, repeats: usize) -> Vec<Fold> {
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_split_is_seeded_disjoint_and_complete() {
        let a = folds(Split::Random, 120, 0.8, 42, 3);
        assert_eq!(a.len(), 3);
        assert_eq!(a, folds(Split::Random, 120, 0.8, 42, 3));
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
        let f = folds(Split::KFold(5), 23, 0.8, 1, 1);
        let mut tested: Vec<usize> = f.iter().flat_map(|f| f.test.clone()).collect();
        tested.sort_unstable();
        assert_eq!(tested, (0..23).collect::<Vec<_>>());
    }

    #[test]
    fn parses_names() {
        assert_eq!(Split::parse("kfold:5"), Ok(Split::KFold(5)));
        assert!(Split::parse("kfold:1").is_err());
        assert!(Split::parse("shuffle").is_err());
        let s = folds(Split::Sequential, 10, 0.8, 0, 1);
        assert_eq!(s[0].test, vec![8, 9]);
    }
}

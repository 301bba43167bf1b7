//! The rule that chooses among scored candidate models, and decides whether any of them
//! earns its place over the nominal robot. Pure: it sees only held-out scores per fold.
//!
//! - Candidates are visited from the simplest to the richest (fewer model parts first,
//!   then the stronger prior). The nominal robot (setup fitted) is the first incumbent;
//!   a later candidate replaces the incumbent only if it is **clearly better**: a lower
//!   pooled score by more than the standard error of the paired per-fold differences,
//!   and better in most folds (more than half). A smaller score by less than its spread
//!   is no reason to add terms or loosen the prior.
//! - The first candidate to replace the nominal robot must also lower its score by at
//!   least [`NOMINAL_MARGIN`]. When none does, the verdict is `nominal`, and the
//!   calibration returns the nominal robot with its setup.
//! - A candidate whose model parts (compliance, a harmonic order) make corrections that
//!   are not stable across the folds is not eligible: see [`STABLE_SPREAD`].

/// A part is stable across the folds when the fold-to-fold spread of the correction it
/// makes at the training poses is at most this share of the correction's size.
pub const STABLE_SPREAD: f64 = 0.5;

/// The least share by which a calibration must lower the held-out score of the nominal
/// robot to be used at all.
pub const NOMINAL_MARGIN: f64 = 0.05;

/// Held-out (sum of squares, count) of every fold, in fold order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FoldScores(pub Vec<(f64, usize)>);

impl FoldScores {
    /// The RMSE over every held-out point of every fold.
    pub fn pooled_rmse(&self) -> f64 {
        let (sum, n) = self
            .0
            .iter()
            .fold((0.0, 0usize), |(s, n), f| (s + f.0, n + f.1));
        (sum / n.max(1) as f64).sqrt()
    }

    /// The RMSE of every fold.
    pub fn fold_rmse(&self) -> Vec<f64> {
        self.0
            .iter()
            .map(|f| (f.0 / f.1.max(1) as f64).sqrt())
            .collect()
    }

    /// The standard error of the pooled RMSE, from the spread of the folds' mean squares.
    pub fn standard_error(&self) -> f64 {
        let means: Vec<f64> = self.mean_squares();
        let se_mse = super::metrics::spread(&means) / (means.len().max(1) as f64).sqrt();
        se_mse / (2.0 * self.pooled_rmse().max(f64::MIN_POSITIVE))
    }

    fn mean_squares(&self) -> Vec<f64> {
        self.0
            .iter()
            .filter(|f| f.1 > 0)
            .map(|f| f.0 / f.1 as f64)
            .collect()
    }
}

/// How `a` compares with `b` on the same folds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Folds where `a` scores lower, of all folds.
    pub wins: usize,
    pub folds: usize,
    /// Pooled mean square of `b` minus that of `a` (positive: `a` is better), and the
    /// standard error of that difference from the per-fold differences.
    pub gain: f64,
    pub gain_se: f64,
}

impl Comparison {
    /// Better by more than the standard error of the paired differences, and in more than
    /// half of the folds. (Paired: the folds differ from each other far more than two
    /// candidates differ on one fold, and that spread says nothing about which is better.)
    pub fn is_clear(&self) -> bool {
        self.gain > self.gain_se && 2 * self.wins > self.folds
    }
}

/// Compares `a` with `b` fold by fold (both scored on the same folds).
pub fn compare(a: &FoldScores, b: &FoldScores) -> Comparison {
    let pairs: Vec<((f64, usize), (f64, usize))> =
        a.0.iter().copied().zip(b.0.iter().copied()).collect();
    let total: usize = pairs.iter().map(|p| p.0.1).sum();
    let gain = pairs.iter().map(|(x, y)| y.0 - x.0).sum::<f64>() / total.max(1) as f64;
    let diffs: Vec<f64> = pairs
        .iter()
        .filter(|p| p.0.1 > 0)
        .map(|(x, y)| (y.0 - x.0) / x.1 as f64)
        .collect();
    let gain_se = super::metrics::spread(&diffs) / (diffs.len().max(1) as f64).sqrt();
    Comparison {
        wins: pairs
            .iter()
            .filter(|(x, y)| (x.0 / x.1.max(1) as f64) < (y.0 / y.1.max(1) as f64))
            .count(),
        folds: pairs.len(),
        gain,
        gain_se,
    }
}

/// What the rule knows of one candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry<'a> {
    pub scores: &'a FoldScores,
    /// Model parts, counted by their share of parameters.
    pub complexity: usize,
    /// The prior's strength as its standard deviation (mm; infinite for none).
    pub prior_sigma: f64,
    /// Whether every model part's values are stable across the folds.
    pub stable: bool,
}

/// The index of the chosen entry (see the module doc); entries must not be empty.
///
/// The nominal robot is the first incumbent: the walk starts from it, and the first
/// candidate to replace it must pass [`beats_nominal`]. When none does, the walk is
/// repeated without it, so that the report still names the model the rule would have used
/// (its verdict is then `nominal`).
pub fn choose(entries: &[Entry<'_>], nominal: &FoldScores) -> usize {
    let mut order: Vec<usize> = (0..entries.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (&entries[a], &entries[b]);
        x.complexity
            .cmp(&y.complexity)
            .then(x.prior_sigma.total_cmp(&y.prior_sigma))
            .then(a.cmp(&b))
    });
    let eligible: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&c| entries[c].stable)
        .collect();
    walk(entries, &eligible, Some(nominal))
        .or_else(|| walk(entries, &eligible, None))
        .unwrap_or(order[0])
}

/// The walk over `order`: the incumbent (at first the nominal robot when it is given,
/// else the first of `order`) gives way to a later candidate that is clearly better.
fn walk(entries: &[Entry<'_>], order: &[usize], nominal: Option<&FoldScores>) -> Option<usize> {
    let mut incumbent: Option<usize> = None;
    for &c in order {
        let x = entries[c].scores;
        let better = match (incumbent, nominal) {
            (Some(i), _) => compare(x, entries[i].scores).is_clear(),
            (None, Some(n)) => beats_nominal(x, n),
            (None, None) => true,
        };
        if better {
            incumbent = Some(c);
        }
    }
    incumbent
}

/// Whether `scores` beat the nominal robot's clearly ([`Comparison::is_clear`]) and by at
/// least [`NOMINAL_MARGIN`].
pub fn beats_nominal(scores: &FoldScores, nominal: &FoldScores) -> bool {
    compare(scores, nominal).is_clear()
        && scores.pooled_rmse() <= (1.0 - NOMINAL_MARGIN) * nominal.pooled_rmse()
}

/// Whether the chosen model is used, and why.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Calibrated(String),
    Nominal(String),
}

impl Verdict {
    /// The JSON name: `calibrated` or `nominal`.
    pub fn name(&self) -> &'static str {
        match self {
            Verdict::Calibrated(_) => "calibrated",
            Verdict::Nominal(_) => "nominal",
        }
    }

    pub fn reason(&self) -> &str {
        match self {
            Verdict::Calibrated(r) | Verdict::Nominal(r) => r,
        }
    }

    pub fn is_nominal(&self) -> bool {
        matches!(self, Verdict::Nominal(_))
    }
}

/// The verdict on `chosen` against the nominal robot on the same folds.
pub fn verdict(chosen: &FoldScores, nominal: &FoldScores) -> Verdict {
    let c = compare(chosen, nominal);
    let (after, before) = (chosen.pooled_rmse(), nominal.pooled_rmse());
    let figures = format!(
        "held-out RMSE {after:.4} against {before:.4} for the nominal robot, better in {} of {} folds",
        c.wins, c.folds
    );
    if beats_nominal(chosen, nominal) {
        Verdict::Calibrated(figures)
    } else {
        Verdict::Nominal(format!(
            "no candidate is clearly better than the nominal robot on the held-out folds ({figures}; needed: better in most folds, by more than the spread and by at least {:.0}%)",
            100.0 * NOMINAL_MARGIN
        ))
    }
}

/// The relative spread of a part's effect across folds (`effects[fold]`, one vector per
/// fold over the same points): the fold-to-fold standard deviation, as the root of the
/// summed variances over the vector, divided by the norm of the mean vector. Zero with
/// one fold or an empty vector; infinite when the mean is zero but the effects vary.
pub fn relative_spread(effects: &[Vec<f64>]) -> f64 {
    let Some(width) = effects.first().map(Vec::len) else {
        return 0.0;
    };
    if effects.len() < 2 || width == 0 {
        return 0.0;
    }
    let (mut var, mut mean2) = (0.0, 0.0);
    for k in 0..width {
        let column: Vec<f64> = effects.iter().map(|v| v[k]).collect();
        let mean = column.iter().sum::<f64>() / column.len() as f64;
        var += super::metrics::spread(&column).powi(2);
        mean2 += mean * mean;
    }
    if mean2 > 0.0 {
        (var / mean2).sqrt()
    } else if var > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scores(fold_rmse: &[f64]) -> FoldScores {
        FoldScores(fold_rmse.iter().map(|r| (r * r * 10.0, 10)).collect())
    }

    /// A nominal robot that every test candidate beats.
    fn far_worse() -> FoldScores {
        scores(&[5.0; 5])
    }

    fn entry(s: &FoldScores, complexity: usize, sigma: f64) -> Entry<'_> {
        Entry {
            scores: s,
            complexity,
            prior_sigma: sigma,
            stable: true,
        }
    }

    #[test]
    fn a_lower_average_from_one_fold_does_not_win() {
        let simple = scores(&[0.50, 0.50, 0.50, 0.50, 0.50]);
        // Much better on one fold, slightly worse on the other four.
        let rich = scores(&[0.10, 0.51, 0.51, 0.51, 0.51]);
        let c = compare(&rich, &simple);
        assert!(c.gain > 0.0 && c.wins == 1 && !c.is_clear());
        assert_eq!(
            choose(
                &[entry(&simple, 0, 1.0), entry(&rich, 1, 1.0)],
                &far_worse()
            ),
            0
        );
        // Better in every fold by a consistent margin: it wins.
        let better = scores(&[0.40, 0.41, 0.39, 0.40, 0.42]);
        assert_eq!(
            choose(
                &[entry(&simple, 0, 1.0), entry(&better, 1, 1.0)],
                &far_worse()
            ),
            1
        );
    }

    #[test]
    fn the_stronger_prior_is_kept_unless_a_looser_one_is_clearly_better() {
        let strong = scores(&[0.50, 0.52, 0.49, 0.51, 0.50]);
        let loose = scores(&[0.49, 0.52, 0.50, 0.50, 0.50]);
        // The looser prior is listed first; the strong one is still the incumbent.
        assert_eq!(
            choose(
                &[entry(&loose, 0, 30.0), entry(&strong, 0, 1.0)],
                &far_worse()
            ),
            1
        );
        // An unstable part is never chosen, however good its score.
        let tiny = scores(&[0.1; 5]);
        let mut unstable = entry(&tiny, 1, 1.0);
        unstable.stable = false;
        assert_eq!(choose(&[entry(&strong, 0, 1.0), unstable], &far_worse()), 0);
    }

    #[test]
    fn the_walk_starts_from_the_nominal_robot() {
        let nominal = scores(&[0.50, 0.50, 0.50, 0.50, 0.50]);
        // The strongest prior is hardly better than nominal; the looser one clearly is.
        let strong = scores(&[0.49, 0.50, 0.49, 0.50, 0.49]);
        let loose = scores(&[0.30, 0.32, 0.31, 0.29, 0.30]);
        let entries = [entry(&strong, 0, 1.0), entry(&loose, 0, 10.0)];
        assert_eq!(choose(&entries, &nominal), 1);
        // Only the looser one is compared with the strong one: not clearly better.
        let close = scores(&[0.48, 0.50, 0.49, 0.49, 0.50]);
        assert!(!compare(&close, &strong).is_clear());
        // Nothing beats nominal: the report still names the rule's choice without it.
        let entries = [entry(&strong, 0, 1.0), entry(&close, 0, 10.0)];
        assert_eq!(choose(&entries, &nominal), 0);
        assert!(verdict(&strong, &nominal).is_nominal());
    }

    #[test]
    fn the_nominal_robot_wins_unless_clearly_beaten() {
        let nominal = scores(&[1.0, 1.0, 1.0, 1.0]);
        let v = verdict(&scores(&[0.5, 0.6, 0.5, 0.55]), &nominal);
        assert_eq!(v.name(), "calibrated");
        assert_eq!(
            v.reason(),
            "held-out RMSE 0.5391 against 1.0000 for the nominal robot, better in 4 of 4 folds"
        );
        let v = verdict(&scores(&[0.2, 1.1, 1.1, 1.05]), &nominal);
        assert!(v.is_nominal(), "{v:?}");
        assert!(
            v.reason().contains("better in 1 of 4 folds"),
            "{}",
            v.reason()
        );
        // Clearly but barely better: under the margin.
        assert!(verdict(&scores(&[0.98, 0.98, 0.98, 0.98]), &nominal).is_nominal());
    }

    #[test]
    fn relative_spread_of_part_effects() {
        assert_eq!(relative_spread(&[vec![1.0, 2.0]]), 0.0);
        let steady = [vec![1.0, -2.0], vec![1.1, -2.1], vec![0.9, -1.9]];
        assert!(relative_spread(&steady) < 0.1);
        let wild = [vec![1.0, 0.0], vec![-1.0, 0.5], vec![0.2, -0.5]];
        assert!(relative_spread(&wild) > 1.0);
        assert_eq!(relative_spread(&[vec![0.0], vec![0.0]]), 0.0);
    }
}

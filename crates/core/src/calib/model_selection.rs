//! Automatic model selection: the prior strength of LM and the optional model terms
//! (gravity compliance, joint harmonics) are chosen by cross-validation inside the
//! training points only, over folds that ask the fit to extrapolate (left-out recordings,
//! pose groups or workspace regions: [`super::inner_split`]), so the choice is judged by
//! how the calibrated robot does where it did not see poses, and the test points never
//! influence it.
//!
//! Every candidate and the nominal robot (setup fitted) are scored on the same folds; the
//! rule of [`super::selection_rule`] keeps the simplest candidate with the strongest
//! prior unless a richer one is clearly better, and returns the verdict `nominal` when
//! no candidate clearly beats the nominal robot.
//!
//! A second round ([`extend`]) can score a ladder of richer candidates beyond the first
//! round's choice (a tracker's higher joint harmonics at the chosen prior) on the same
//! inner folds, warm-started from the choice's fits, and the rule chooses again among all.

use super::fitting::{ModelSpec, before_fit, held_out_residuals, lm_fit, sessions_seen};
use super::identify::PinnedParameter;
use super::inner_split::{self, FoldKind};
use super::params::{Group, Measurement, ModelKind};
use super::plausible::implausible;
use super::prior::PriorSettings;
use super::residual::MeasurementModel;
use super::selection::data_identifiable;
use super::selection_rule::{
    Entry, FoldScores, STABLE_SPREAD, Verdict, choose, relative_spread, verdict,
};
use super::solve::lm::LmOptions;
use super::split::Fold;
use cablecal_model::point::Dataset;
use rayon::prelude::*;

/// The optional model parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Terms {
    pub compliance: bool,
    /// The highest harmonic order of the joint errors (0: none, 1: `+harmonic`, N:
    /// `+harmonic:N`).
    pub harmonic: u8,
}

impl Terms {
    /// The `--model` name: `dh`, `hayati+compliance`, ...
    pub fn name(self, base: ModelKind) -> String {
        let mut s = match base {
            ModelKind::Dh => "dh".to_string(),
            ModelKind::Hayati => "hayati".to_string(),
        };
        if self.compliance {
            s.push_str("+compliance");
        }
        match self.harmonic {
            0 => {}
            1 => s.push_str("+harmonic"),
            n => s.push_str(&format!("+harmonic:{n}")),
        }
        s
    }

    /// The groups these terms leave fixed in a layout whose harmonics go up to
    /// `layout_order`.
    pub fn fixed_groups(self, layout_order: usize) -> Vec<Group> {
        let mut g = Vec::new();
        if !self.compliance {
            g.push(Group::Compliance);
        }
        let top = u8::try_from(layout_order).unwrap_or(u8::MAX);
        g.extend((self.harmonic.saturating_add(1)..=top).map(Group::Harmonic));
        g
    }

    /// Optional terms counted by their parameters' share: one for the compliance, two
    /// per harmonic order (twelve parameters each on a six-joint arm).
    fn complexity(self) -> usize {
        usize::from(self.compliance) + 2 * usize::from(self.harmonic)
    }
}

/// The highest harmonic order the selection offers a tracker. Orders above it fitted the
/// UR10 series better within a recording and worse on its parts the fit did not see
/// (docs/calibrate.md, "Higher joint harmonics").
pub const TRACKER_MAX_HARMONIC: u8 = 4;

/// Prior standard deviations (mm) of the candidate grid; the angle's is a tenth of it in
/// degrees (0.1° turns a 300 mm link by about half a millimetre). From far tighter than
/// to far looser than any manufacturing error.
pub const PRIOR_GRID_MM: [f64; 6] = [0.3, 1.0, 3.0, 10.0, 30.0, 100.0];

/// One candidate model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub terms: Terms,
    pub prior: Option<PriorSettings>,
}

impl Candidate {
    /// `"dh+compliance, prior 10 mm / 1 deg"`.
    pub fn describe(&self, base: ModelKind) -> String {
        match self.prior {
            Some(p) => format!(
                "{}, prior {} mm / {} deg",
                self.terms.name(base),
                p.sigma_mm,
                p.sigma_deg
            ),
            None => format!("{}, no prior", self.terms.name(base)),
        }
    }

    /// How many optional model terms it has (harmonics count double: twelve parameters).
    fn complexity(&self) -> usize {
        self.terms.complexity()
    }
}

/// The candidate grid: every term set of `terms` with every prior of `priors`.
pub fn grid(terms: &[Terms], priors: &[Option<PriorSettings>]) -> Vec<Candidate> {
    terms
        .iter()
        .flat_map(|&t| {
            priors
                .iter()
                .map(move |&prior| Candidate { terms: t, prior })
        })
        .collect()
}

/// The priors of [`PRIOR_GRID_MM`], strongest first.
pub fn prior_grid() -> Vec<Option<PriorSettings>> {
    PRIOR_GRID_MM
        .iter()
        .map(|&mm| {
            Some(PriorSettings {
                sigma_mm: mm,
                sigma_deg: mm / 10.0,
                ..PriorSettings::default()
            })
        })
        .collect()
}

/// One candidate's inner cross-validation score.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    pub candidate: Candidate,
    /// The held-out (sum of squares, count) of every inner fold.
    pub folds: FoldScores,
    /// The most implausible DH values of any inner fold's fit.
    pub implausible: usize,
    /// The relative spread across the inner folds of the correction every model part makes
    /// at the training poses (see [`relative_spread`]): `("compliance", 0.08)`,
    /// `("harmonic:1", 0.9)`, ...
    pub part_spread: Vec<(String, f64)>,
    /// Its fit on every inner fold, in fold order (where a second round starts).
    pub fits: Vec<Vec<f64>>,
}

impl Scored {
    /// Pooled RMSE over every inner held-out point, mm.
    pub fn rmse(&self) -> f64 {
        self.folds.pooled_rmse()
    }

    /// The standard error of [`Scored::rmse`], mm.
    pub fn standard_error(&self) -> f64 {
        self.folds.standard_error()
    }

    /// Whether every model part's correction is stable across the folds.
    pub fn is_stable(&self) -> bool {
        self.part_spread.iter().all(|(_, s)| *s <= STABLE_SPREAD)
    }
}

/// The outcome of a selection.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// How the candidates were scored, in words, with the fold sizes.
    pub criterion: String,
    /// What the inner folds hold out.
    pub kind: FoldKind,
    /// The inner folds (indices into the training points).
    pub folds: Vec<Fold>,
    pub scored: Vec<Scored>,
    /// The nominal robot (setup fitted on each inner fold's training points) on the
    /// same folds.
    pub nominal: FoldScores,
    /// Index into `scored`.
    pub chosen: usize,
    /// Whether the choice beats the nominal robot clearly enough to be used.
    pub verdict: Verdict,
}

impl Selection {
    pub fn chosen(&self) -> Candidate {
        self.scored[self.chosen].candidate
    }

    /// Held-out points of every inner fold.
    pub fn fold_sizes(&self) -> Vec<usize> {
        self.folds.iter().map(|f| f.test.len()).collect()
    }

    /// The expected error on unseen regions (or recordings): the chosen model's pooled
    /// held-out RMSE, or the nominal robot's when the calibration returned it
    /// (`nominal_returned`: the verdict was applied, see `FoldResult::nominal`).
    pub fn unseen_rmse(&self, nominal_returned: bool) -> f64 {
        if nominal_returned {
            self.nominal.pooled_rmse()
        } else {
            self.scored[self.chosen].rmse()
        }
    }

    /// Chooses by the rule of [`super::selection_rule`] and judges the choice against the
    /// nominal robot.
    fn decide(&mut self) {
        let entries: Vec<Entry<'_>> = self
            .scored
            .iter()
            .map(|s| Entry {
                scores: &s.folds,
                complexity: s.candidate.complexity(),
                prior_sigma: s.candidate.prior.map_or(f64::INFINITY, |p| p.sigma_mm),
                stable: s.is_stable(),
            })
            .collect();
        self.chosen = choose(&entries, &self.nominal);
        self.verdict = verdict(&self.scored[self.chosen].folds, &self.nominal);
    }
}

/// What the selection needs of the calibration around it.
pub struct Context<'a> {
    pub spec: ModelSpec<'a>,
    /// The starting vector (nominal robot, first anchor guess).
    pub x_nom: &'a [f64],
    /// The anchor and offset parameters the "before" fit may move.
    pub setup: &'a [usize],
    /// The structurally free parameters of each term set of the candidates.
    pub free_of: &'a [(Terms, Vec<usize>)],
    pub pinned: &'a [PinnedParameter],
    pub lm: LmOptions,
    pub seed: u64,
}

/// One candidate on one inner fold: the held-out (sum of squares, count), the number of
/// implausible DH values of the fit, and the fit.
type FoldScore = ((f64, usize), usize, Vec<f64>);

/// Everything scored on one inner fold: the nominal robot's held-out score and every
/// candidate's.
struct FoldOutcome {
    nominal: (f64, usize),
    candidates: Vec<FoldScore>,
}

/// Scores every candidate on one inner fold of `train`, each term set's fits warm-started
/// from its previous (stronger-prior) fit; the term sets run in parallel. `None` when the
/// fold's points are too few.
fn score_fold(
    ctx: &Context<'_>,
    train: &Dataset,
    fold: &Fold,
    candidates: &[Candidate],
) -> Option<FoldOutcome> {
    with_inner(ctx, train, fold, |inner| {
        score_terms(ctx, inner, candidates)
    })
}

/// Most training points an inner fit uses: a larger fold's training points are thinned
/// to an even sample of about this many (every k-th point in recording order). With some
/// forty parameters a few thousand points determine a fit as well as ten thousand; the
/// held-out points are all scored, and the final fit uses every point.
pub const INNER_FIT_POINTS: usize = 4000;

/// The training points of an inner fold, thinned to [`INNER_FIT_POINTS`].
fn inner_fit_points(fold: &Fold) -> Vec<usize> {
    let step = fold.train.len().div_ceil(INNER_FIT_POINTS).max(1);
    fold.train.iter().step_by(step).copied().collect()
}

/// Runs `f` on the models of `fold`'s training and held-out points.
fn with_inner<R>(
    ctx: &Context<'_>,
    train: &Dataset,
    fold: &Fold,
    f: impl FnOnce(&InnerFold<'_>) -> R,
) -> R {
    let fit_set = train.subset(&inner_fit_points(fold));
    let held = train.subset(&fold.test);
    f(&InnerFold {
        fit_model: ctx.spec.build(&fit_set.points),
        held_model: ctx.spec.build(&held.points),
        seen: sessions_seen(&fit_set.points, train.sessions.len()),
    })
}

/// [`score_fold`] on the built models.
fn score_terms(
    ctx: &Context<'_>,
    inner: &InnerFold<'_>,
    candidates: &[Candidate],
) -> Option<FoldOutcome> {
    let before = before_fit(&inner.fit_model, ctx.x_nom, ctx.setup, &ctx.lm);
    let nominal = held_score(ctx, inner, &before);
    let mut terms: Vec<Terms> = Vec::new();
    for c in candidates {
        if !terms.contains(&c.terms) {
            terms.push(c.terms);
        }
    }
    let chains: Vec<Vec<(usize, FoldScore)>> = terms
        .par_iter()
        .map(|&t| score_chain(ctx, inner, &before, t, candidates))
        .collect::<Option<_>>()?;
    let mut out = vec![((0.0, 0), 0, Vec::new()); candidates.len()];
    for (c, score) in chains.into_iter().flatten() {
        out[c] = score;
    }
    Some(FoldOutcome {
        nominal,
        candidates: out,
    })
}

/// The models of one inner fold.
struct InnerFold<'a> {
    fit_model: MeasurementModel<'a>,
    held_model: MeasurementModel<'a>,
    seen: Vec<bool>,
}

/// The candidates of one term set on one inner fold, in candidate order, each fit
/// warm-started from the one before: (index into `candidates`, score) pairs.
fn score_chain(
    ctx: &Context<'_>,
    fold: &InnerFold<'_>,
    before: &[f64],
    terms: Terms,
    candidates: &[Candidate],
) -> Option<Vec<(usize, FoldScore)>> {
    let free = ctx.free_of.iter().find(|f| f.0 == terms)?;
    let cols = data_identifiable(&fold.fit_model, before, &free.1);
    if fold.fit_model.points.len() <= cols.len() {
        return None;
    }
    let mut start = before.to_vec();
    let mut out = Vec::new();
    for (c, cand) in candidates.iter().enumerate() {
        if cand.terms != terms {
            continue;
        }
        let score = fit_and_score(ctx, fold, &start, &cols, cand);
        start.clone_from(&score.2);
        out.push((c, score));
    }
    Some(out)
}

/// Fits `cand` on an inner fold from `start` over `cols` and scores it on the held-out
/// points.
fn fit_and_score(
    ctx: &Context<'_>,
    fold: &InnerFold<'_>,
    start: &[f64],
    cols: &[usize],
    cand: &Candidate,
) -> FoldScore {
    let x = lm_fit(&fold.fit_model, ctx.x_nom, start, cols, cand.prior, &ctx.lm).x;
    let bad = implausible(ctx.spec.layout, ctx.x_nom, &x, cols, ctx.pinned).len();
    (held_score(ctx, fold, &x), bad, x)
}

/// The held-out (sum of squares, count) of the estimate `x` on an inner fold.
fn held_score(ctx: &Context<'_>, fold: &InnerFold<'_>, x: &[f64]) -> (f64, usize) {
    let r = held_out_residuals(&fold.held_model, x, &fold.seen);
    squares_of(ctx.spec.layout.measurement(), &r)
}

/// A ladder of candidates on one inner fold, each fit warm-started from the one before and
/// the first from `start` (the fold's fit of the candidate the ladder extends).
fn score_ladder_fold(
    ctx: &Context<'_>,
    train: &Dataset,
    fold: &Fold,
    start: &[f64],
    ladder: &[Candidate],
) -> Option<Vec<FoldScore>> {
    with_inner(ctx, train, fold, |inner| {
        let mut start = start.to_vec();
        let mut out = Vec::new();
        for cand in ladder {
            let free = ctx.free_of.iter().find(|f| f.0 == cand.terms)?;
            let cols = data_identifiable(&inner.fit_model, &start, &free.1);
            if inner.fit_model.points.len() <= cols.len() {
                return None;
            }
            let score = fit_and_score(ctx, inner, &start, &cols, cand);
            start.clone_from(&score.2);
            out.push(score);
        }
        Some(out)
    })
}

/// The (sum of squares, count) a candidate is scored by, in the figure its test metric
/// reports: cable-length residuals, or for a tracker the 3-D distance of every point's
/// position (the orientation rows of a pose are not scored; they weigh in the fit).
fn squares_of(m: Measurement, unweighted: &[f64]) -> (f64, usize) {
    let rows = m.rows();
    let sum = unweighted.chunks(rows).map(|c| m.point_square(c)).sum();
    (sum, unweighted.len() / rows)
}

/// Scores every candidate on `train` and chooses one. `None` when the training points are
/// too few to cross-validate. The inner folds run in parallel; their scores are combined
/// in fold order, so the choice does not depend on the number of threads.
pub fn select(ctx: &Context<'_>, train: &Dataset, candidates: &[Candidate]) -> Option<Selection> {
    let plan = inner_split::plan(ctx.spec.layout.nominal_links(), train, ctx.seed)?;
    let per_fold: Vec<FoldOutcome> = plan
        .folds
        .par_iter()
        .map(|fold| score_fold(ctx, train, fold, candidates))
        .collect::<Option<_>>()?;
    let nominal = FoldScores(per_fold.iter().map(|f| f.nominal).collect());
    let per_fold: Vec<Vec<FoldScore>> = per_fold.into_iter().map(|f| f.candidates).collect();
    let mut sel = Selection {
        folds: plan.folds,
        criterion: plan.criterion,
        kind: plan.kind,
        scored: combine(ctx, train, candidates, per_fold),
        nominal,
        chosen: 0,
        verdict: Verdict::Calibrated(String::new()),
    };
    sel.decide();
    Some(sel)
}

/// A second round: scores the `ladder` of candidates (each a step beyond the one before)
/// on the same inner folds as `sel`, every fold's fits warm-started from its fit of
/// `sel`'s choice, and chooses again among all candidates by the same rule.
pub fn extend(
    ctx: &Context<'_>,
    train: &Dataset,
    mut sel: Selection,
    ladder: &[Candidate],
) -> Selection {
    if ladder.is_empty() {
        return sel;
    }
    let starts = &sel.scored[sel.chosen].fits;
    let per_fold: Option<Vec<Vec<FoldScore>>> = sel
        .folds
        .par_iter()
        .zip(starts)
        .map(|(fold, start)| score_ladder_fold(ctx, train, fold, start, ladder))
        .collect();
    if let Some(per_fold) = per_fold {
        sel.scored.extend(combine(ctx, train, ladder, per_fold));
        sel.decide();
    }
    sel
}

/// Refits an inner fold's fit over the free set re-selected at its estimate, as the final
/// fit is refitted: `(model, x, cols, candidate) -> x`, given the fold's training model,
/// its fit, the columns it was fitted over and the candidate.
pub type Refine<'r> =
    dyn Fn(&MeasurementModel<'_>, &[f64], &[usize], &Candidate) -> Vec<f64> + Sync + 'r;

/// Scores the chosen candidate again with every inner fold's fit refined as the final fit
/// will be (directions that become identifiable away from the nominal geometry), and
/// judges it against the nominal robot on those scores: the verdict and the expected
/// error on unseen regions then describe the calibration that is returned. The choice
/// itself stands.
pub fn confirm(
    ctx: &Context<'_>,
    train: &Dataset,
    mut sel: Selection,
    refine: &Refine<'_>,
) -> Selection {
    let chosen = sel.scored[sel.chosen].candidate;
    let Some((_, free)) = ctx.free_of.iter().find(|f| f.0 == chosen.terms) else {
        return sel;
    };
    let fits = &sel.scored[sel.chosen].fits;
    let rescored: Vec<((f64, usize), Vec<f64>)> = sel
        .folds
        .par_iter()
        .zip(fits)
        .map(|(fold, x)| {
            with_inner(ctx, train, fold, |inner| {
                let cols = data_identifiable(&inner.fit_model, x, free);
                let x = refine(&inner.fit_model, x, &cols, &chosen);
                (held_score(ctx, inner, &x), x)
            })
        })
        .collect();
    let s = &mut sel.scored[sel.chosen];
    s.folds = FoldScores(rescored.iter().map(|r| r.0).collect());
    s.fits = rescored.into_iter().map(|r| r.1).collect();
    sel.verdict = verdict(&s.folds, &sel.nominal);
    sel
}

/// Every candidate's pooled score from its per-fold scores (`per_fold[fold][candidate]`).
fn combine(
    ctx: &Context<'_>,
    train: &Dataset,
    candidates: &[Candidate],
    per_fold: Vec<Vec<FoldScore>>,
) -> Vec<Scored> {
    let points = probe_points(train);
    let probe = ctx.spec.build(&points);
    candidates
        .iter()
        .enumerate()
        .map(|(c, &candidate)| {
            let folds = FoldScores(per_fold.iter().map(|f| f[c].0).collect());
            let implausible = per_fold.iter().map(|f| f[c].1).max().unwrap_or(0);
            let fits: Vec<Vec<f64>> = per_fold.iter().map(|f| f[c].2.clone()).collect();
            Scored {
                candidate,
                folds,
                implausible,
                part_spread: part_spreads(ctx, &probe, candidate.terms, &fits),
                fits,
            }
        })
        .collect()
}

/// The relative spread of every model part of `terms` over the fits of the folds: how
/// much the correction the part makes at the `probe` points varies from fold to fold,
/// against its size (see [`relative_spread`]). A part's single values may trade off
/// against each other or weigh little (a wrist's compliance); what it does to the
/// positions is what must hold.
fn part_spreads(
    ctx: &Context<'_>,
    probe: &MeasurementModel<'_>,
    terms: Terms,
    fits: &[Vec<f64>],
) -> Vec<(String, f64)> {
    let layout = ctx.spec.layout;
    let mut parts: Vec<(String, Group)> = Vec::new();
    if terms.compliance {
        parts.push(("compliance".into(), Group::Compliance));
    }
    for k in 1..=terms.harmonic {
        parts.push((format!("harmonic:{k}"), Group::Harmonic(k)));
    }
    parts
        .into_iter()
        .map(|(name, group)| {
            let effects: Vec<Vec<f64>> = fits
                .iter()
                .map(|x| {
                    let mut without = x.clone();
                    for (j, p) in layout.params().iter().enumerate() {
                        if p.group == group {
                            without[j] = ctx.x_nom[j];
                        }
                    }
                    let with = probe.residual_vec(x);
                    let base = probe.residual_vec(&without);
                    with.iter().zip(&base).map(|(a, b)| a - b).collect()
                })
                .collect();
            (name, relative_spread(&effects))
        })
        .collect()
}

/// The points whose corrections a part's stability is judged on: every training point, or
/// an even sample of [`PROBE_POINTS`] of them.
fn probe_points(train: &Dataset) -> Vec<cablecal_model::point::Point> {
    let n = train.points.len();
    let step = n.div_ceil(PROBE_POINTS).max(1);
    train.points.iter().step_by(step).cloned().collect()
}

/// Most points a part's stability is judged on.
const PROBE_POINTS: usize = 1000;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn term_names_and_fixed_groups() {
        assert_eq!(Terms::default().name(ModelKind::Dh), "dh");
        let t = Terms {
            compliance: true,
            harmonic: 1,
        };
        assert_eq!(t.name(ModelKind::Hayati), "hayati+compliance+harmonic");
        assert!(t.fixed_groups(1).is_empty());
        // In a layout carrying harmonics to order 3, order 1 holds orders 2 and 3.
        assert_eq!(
            t.fixed_groups(3),
            vec![Group::Harmonic(2), Group::Harmonic(3)]
        );
        let high = Terms {
            compliance: false,
            harmonic: 16,
        };
        assert_eq!(high.name(ModelKind::Dh), "dh+harmonic:16");
        assert_eq!(high.fixed_groups(16), vec![Group::Compliance]);
        assert_eq!(Terms::default().fixed_groups(2).len(), 3);
    }
}

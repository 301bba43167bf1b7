//! Identifiability: which parameter combinations a single cable length can see.
//!
//! Columns of the Jacobian are normalised to unit length (so millimetres and radians
//! compare), then the SVD gives the rank, the condition number and the null-space
//! combinations. The structural analysis uses wide random poses within the joint limits, so
//! it reflects the model, not a particular data set; the free parameters are then chosen
//! by a pivoted Gram–Schmidt in a fixed priority order (anchor, offsets, DH, tool), and
//! everything else stays at its nominal or configured value: solvers never move along a
//! direction the measurement cannot see.

use super::params::{Group, Layout};
use super::residual::MeasurementModel;
use super::solve::rows::RowModel;
use cablecal_model::point::{Point, Reading};
use cablecal_model::rng::Rng;
use nalgebra::DMatrix;
use serde::Serialize;

/// Relative singular value (of unit-norm columns) below which a direction counts as not
/// identifiable. A direction this weak amplifies measurement noise ten thousand times
/// more than the best-seen one; the classic case is the d2/d3 split of standard DH on
/// nearly parallel axes, which would otherwise run away to metres.
pub const RANK_TOLERANCE: f64 = 1e-4;

/// One combination of parameters the data cannot determine (unit vector in normalised
/// column units; only the larger coefficients are listed).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NullCombination {
    pub relative_singular_value: f64,
    pub terms: Vec<(String, f64)>,
}

impl NullCombination {
    pub fn describe(&self) -> String {
        self.terms
            .iter()
            .map(|(n, c)| format!("{c:+.2}*{n}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// A parameter held at its nominal value because the free ones already produce its effect:
/// its (unit-norm) Jacobian column equals the listed combination of theirs, up to `residual`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PinnedParameter {
    pub parameter: String,
    pub equivalent_to: Vec<(String, f64)>,
    pub residual: f64,
}

impl PinnedParameter {
    pub fn describe(&self) -> String {
        let terms: Vec<String> = self
            .equivalent_to
            .iter()
            .map(|(n, c)| format!("{c:+.2}*{n}"))
            .collect();
        if terms.is_empty() {
            format!("{} has no effect on the cable length", self.parameter)
        } else {
            format!("{} acts as {}", self.parameter, terms.join(" "))
        }
    }
}

/// Result of an SVD analysis of normalised Jacobian columns.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    pub parameters: Vec<String>,
    pub singular_values: Vec<f64>,
    pub rank: usize,
    pub condition_number: f64,
    pub unidentifiable: Vec<NullCombination>,
    /// Candidates left out of the free set, with what they are equivalent to.
    pub pinned: Vec<PinnedParameter>,
}

/// Normalises the columns of `jac` to unit norm. Columns far below the largest one (a
/// parameter the model does not depend on at this point, up to rounding) become zero.
pub fn normalise_columns(jac: &mut DMatrix<f64>) {
    let largest = jac.column_iter().map(|c| c.norm()).fold(0.0, f64::max);
    for mut c in jac.column_iter_mut() {
        let n = c.norm();
        if n > 1e-10 * largest {
            c /= n;
        } else {
            c.fill(0.0);
        }
    }
}

/// The Gram matrix of `jac` with its columns normalised by [`normalise_columns`], from the
/// Gram matrix `jacᵀ jac` itself.
pub fn normalised_gram(mut gram: DMatrix<f64>) -> DMatrix<f64> {
    let n = gram.nrows();
    let norms: Vec<f64> = (0..n).map(|c| gram[(c, c)].max(0.0).sqrt()).collect();
    let largest = norms.iter().copied().fold(0.0, f64::max);
    let scale: Vec<f64> = norms
        .iter()
        .map(|&v| if v > 1e-10 * largest { 1.0 / v } else { 0.0 })
        .collect();
    for j in 0..n {
        for i in 0..n {
            gram[(i, j)] *= scale[i] * scale[j];
        }
    }
    gram
}

/// SVD analysis of `jac` (columns already normalised) whose columns are `names`.
pub fn analyse(jac: &DMatrix<f64>, names: &[String]) -> Analysis {
    let k = jac.ncols();
    if k == 0 || jac.nrows() == 0 {
        return Analysis {
            parameters: names.to_vec(),
            singular_values: Vec::new(),
            rank: 0,
            condition_number: f64::INFINITY,
            unidentifiable: Vec::new(),
            pinned: Vec::new(),
        };
    }
    let svd = jac.clone().svd(false, true);
    let v_t = svd.v_t.expect("requested V");
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let sv: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let smax = sv[0];
    let mut sv_full = sv.clone();
    sv_full.resize(k, 0.0);
    let rank = sv_full
        .iter()
        .filter(|&&s| s > RANK_TOLERANCE * smax)
        .count();
    let mut unidentifiable = null_combinations(jac, &v_t, &order, &sv, names);
    // Tall matrices with fewer rows than columns have fewer singular values than columns.
    if sv.len() < k {
        for _ in sv.len()..k {
            unidentifiable.push(NullCombination {
                relative_singular_value: 0.0,
                terms: vec![("(fewer points than parameters)".into(), 1.0)],
            });
        }
    }
    let smin = sv_full[k - 1];
    Analysis {
        parameters: names.to_vec(),
        singular_values: sv_full.iter().map(|s| s / smax).collect(),
        rank,
        condition_number: if smin > 0.0 {
            smax / smin
        } else {
            f64::INFINITY
        },
        unidentifiable,
        pinned: Vec::new(),
    }
}

/// Relative singular value below which a direction is unidentifiable to rounding: the SVD
/// returns an arbitrary basis of the subspace such directions span (it changes with the
/// last bits of the Jacobian), so [`null_combinations`] reports a canonical one instead.
const EXACTLY_NULL: f64 = 1e-10;

/// Least magnitude of a pivot of [`canonical_basis`] (its rows start at unit length).
const CANONICAL_PIVOT_MIN: f64 = 1e-6;

/// The combinations of [`Analysis::unidentifiable`], weakest last: the right singular
/// vectors of relative singular value up to [`RANK_TOLERANCE`], except that those below
/// [`EXACTLY_NULL`] are replaced by the canonical basis of their span, each reported with
/// its own relative size `|jac v| / s_max`.
fn null_combinations(
    jac: &DMatrix<f64>,
    v_t: &DMatrix<f64>,
    order: &[usize],
    sv: &[f64],
    names: &[String],
) -> Vec<NullCombination> {
    let smax = sv[0];
    let mut out = Vec::new();
    let mut exact = Vec::new();
    for (pos, &i) in order.iter().enumerate() {
        let rel = sv[pos] / smax;
        if rel > RANK_TOLERANCE {
            continue;
        }
        let v: Vec<f64> = v_t.row(i).iter().copied().collect();
        if rel < EXACTLY_NULL {
            exact.push(v);
        } else {
            out.push(combination(v.into_iter(), names, rel));
        }
    }
    for v in canonical_basis(exact) {
        let size = (jac * nalgebra::DVector::from_column_slice(&v)).norm() / smax;
        out.push(combination(v.into_iter(), names, size));
    }
    out
}

/// The basis of the span of `rows` (orthonormal vectors) in reduced row echelon form with
/// pivots taken from the last column backwards, each row scaled to unit length: the same
/// basis whichever basis of the span comes in. A later parameter (the identifiability
/// order puts the ones to hold last) is thus written as a combination of earlier ones, as
/// the pinned parameters are. Rows are returned in the order of their pivot columns.
fn canonical_basis(mut rows: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
    let d = rows.len();
    let k = rows.first().map_or(0, Vec::len);
    let mut pivot_of = vec![None; d];
    for c in (0..k).rev() {
        let free = (0..d).filter(|&r| pivot_of[r].is_none());
        let Some(r) = free.max_by(|&a, &b| rows[a][c].abs().total_cmp(&rows[b][c].abs())) else {
            break;
        };
        if rows[r][c].abs() < CANONICAL_PIVOT_MIN {
            continue;
        }
        let p = rows[r][c];
        rows[r].iter_mut().for_each(|v| *v /= p);
        let pivot = rows[r].clone();
        for (o, row) in rows.iter_mut().enumerate() {
            let f = row[c];
            if o != r && f != 0.0 {
                row.iter_mut().zip(&pivot).for_each(|(v, q)| *v -= f * q);
            }
        }
        pivot_of[r] = Some(c);
    }
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by_key(|&r| pivot_of[r].unwrap_or(usize::MAX));
    order
        .into_iter()
        .map(|r| {
            let norm = rows[r].iter().map(|v| v * v).sum::<f64>().sqrt();
            rows[r]
                .iter()
                .map(|v| v / norm.max(f64::MIN_POSITIVE))
                .collect()
        })
        .collect()
}

/// A square matrix with the singular values and right singular vectors of `jac`: for a
/// tall one its triangular factor `R` (`jac = Q R`), which makes an [`analyse`] of a long
/// data Jacobian a fraction of the work. (Where singular values coincide, as in an exactly
/// unidentifiable subspace, the SVD may then pick another basis of that subspace.)
pub fn reduced(jac: DMatrix<f64>) -> DMatrix<f64> {
    if jac.nrows() > jac.ncols() {
        jac.qr().r()
    } else {
        jac
    }
}

fn combination(v: impl Iterator<Item = f64>, names: &[String], rel: f64) -> NullCombination {
    let mut terms: Vec<(String, f64)> = v
        .zip(names)
        .filter(|(c, _)| c.abs() >= 0.1)
        .map(|(c, n)| (n.clone(), c))
        .collect();
    terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    if terms.first().is_some_and(|t| t.1 < 0.0) {
        terms.iter_mut().for_each(|t| t.1 = -t.1);
    }
    NullCombination {
        relative_singular_value: rel,
        terms,
    }
}

/// Picks a maximal subset of the (normalised) columns of `jac`, visiting them in order and
/// keeping a column only if the smallest singular value of the kept set stays above
/// `tolerance` times the largest singular value of the whole matrix. Returns positions.
pub fn independent_columns(jac: &DMatrix<f64>, tolerance: f64) -> Vec<usize> {
    let gram = jac.transpose() * jac;
    let k = gram.nrows();
    if k == 0 {
        return Vec::new();
    }
    let top = gram.clone().symmetric_eigen().eigenvalues.max();
    let floor = tolerance * tolerance * top;
    let mut chosen: Vec<usize> = Vec::new();
    for c in 0..k {
        if gram[(c, c)] <= floor {
            continue;
        }
        chosen.push(c);
        let sub = DMatrix::from_fn(chosen.len(), chosen.len(), |i, j| {
            gram[(chosen[i], chosen[j])]
        });
        if sub.symmetric_eigen().eigenvalues.min() < floor {
            chosen.pop();
        }
    }
    chosen
}

/// For every column not in `chosen`, its least-squares expression in the chosen columns.
fn pinned_equivalents(
    jac: &DMatrix<f64>,
    chosen: &[usize],
    names: &[String],
) -> Vec<PinnedParameter> {
    let span = Span::of(jac, chosen);
    (0..jac.ncols())
        .filter(|c| !chosen.contains(c))
        .map(|c| {
            let (coef, residual) = span.express(jac, c);
            let mut terms: Vec<(String, f64)> = coef
                .iter()
                .zip(chosen)
                .filter(|(v, _)| v.abs() >= 0.05)
                .map(|(v, &k)| (names[k].clone(), *v))
                .collect();
            terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            PinnedParameter {
                parameter: names[c].clone(),
                equivalent_to: if jac.column(c).norm() == 0.0 {
                    Vec::new()
                } else {
                    terms
                },
                residual,
            }
        })
        .collect()
}

/// The span of some columns of a matrix, for expressing other columns in it.
pub struct Span {
    basis: DMatrix<f64>,
    solver: SpanSolver,
}

/// How a [`Span`] solves its least-squares problems: a Householder QR of a tall basis of
/// full rank (the common case, and a fraction of the work of an SVD with its left vectors
/// on a long Jacobian), or an SVD of any other.
enum SpanSolver {
    /// The factorisation and its triangular factor.
    Qr(
        Box<nalgebra::QR<f64, nalgebra::Dyn, nalgebra::Dyn>>,
        DMatrix<f64>,
    ),
    Svd(Box<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>>),
    /// The span of no columns (or of columns without rows): nothing is in it.
    Empty,
}

/// Least ratio of the smallest to the largest diagonal entry of a span's triangular factor
/// for the QR to solve its least-squares problems (the SVD's own tolerance, 1e-12, relative).
const SPAN_QR_MIN_RATIO: f64 = 1e-10;

impl Span {
    /// The span of the columns `cols` of `jac`.
    pub fn of(jac: &DMatrix<f64>, cols: &[usize]) -> Span {
        let basis = DMatrix::from_fn(jac.nrows(), cols.len(), |i, j| jac[(i, cols[j])]);
        if basis.is_empty() {
            return Span {
                basis,
                solver: SpanSolver::Empty,
            };
        }
        let solver = Self::qr_of(&basis)
            .unwrap_or_else(|| SpanSolver::Svd(Box::new(basis.clone().svd(true, true))));
        Span { basis, solver }
    }

    /// The QR of a tall `basis` of full rank, or `None`.
    fn qr_of(basis: &DMatrix<f64>) -> Option<SpanSolver> {
        let (m, k) = basis.shape();
        if k == 0 || m < k {
            return None;
        }
        let qr = basis.clone().qr();
        let r = qr.r();
        let diag = r.diagonal().map(f64::abs);
        (diag.min() > SPAN_QR_MIN_RATIO * diag.max()).then(|| SpanSolver::Qr(Box::new(qr), r))
    }

    /// Least-squares coefficients of column `c` of `jac` in the span, and the norm of what
    /// the span leaves of it (the whole column when it cannot be solved).
    pub fn express(&self, jac: &DMatrix<f64>, c: usize) -> (nalgebra::DVector<f64>, f64) {
        let col = jac.column(c).into_owned();
        let unsolved = || (nalgebra::DVector::zeros(self.basis.ncols()), col.norm());
        match &self.solver {
            SpanSolver::Qr(qr, r) => {
                let k = self.basis.ncols();
                let mut rotated = col.clone();
                qr.q_tr_mul(&mut rotated);
                let head = rotated.rows(0, k).into_owned();
                match r.solve_upper_triangular(&head) {
                    Some(coef) => (coef, rotated.rows(k, rotated.len() - k).norm()),
                    None => unsolved(),
                }
            }
            SpanSolver::Svd(svd) => match svd.solve(&col, 1e-12) {
                Ok(coef) => {
                    let residual = (&self.basis * &coef - &col).norm();
                    (coef, residual)
                }
                Err(_) => unsolved(),
            },
            SpanSolver::Empty => unsolved(),
        }
    }
}

/// Drops only columns that are dependent to rounding precision (a session with no
/// training point, a parameter that cannot matter for these poses), using a Gram–Schmidt
/// pass in column order with a relative residual tolerance of `1e-10`. The common case,
/// every non-zero column clearly independent of those before it, is recognised from the
/// Cholesky factor of `jacᵀ jac` (one blocked product) with the same result; the
/// Gram–Schmidt pass runs only when some column comes near dependence.
pub fn exactly_independent_columns(jac: &DMatrix<f64>) -> Vec<usize> {
    clearly_independent(jac).unwrap_or_else(|| gram_schmidt_independent(jac))
}

/// Least squared share of a column's norm that must lie outside the span of the columns
/// before it, as the Cholesky factor of the Gram matrix computes it after its error bound
/// is taken off, for [`clearly_independent`] to call it independent: a relative residual
/// of 1e-4, a million times the Gram–Schmidt tolerance.
const CLEAR_RESIDUAL_SQUARED: f64 = 1e-8;

/// The non-zero columns of `jac`, if each one is clearly independent of those before it
/// ([`CLEAR_RESIDUAL_SQUARED`]); `None` if any is not.
fn clearly_independent(jac: &DMatrix<f64>) -> Option<Vec<usize>> {
    clearly_independent_by_gram(&crate::calib::normal::gram_of(jac), jac.nrows())
}

/// [`clearly_independent`] from the Gram matrix `JᵀJ` of a matrix of `rows` rows. The
/// squared residual of a column is the Schur complement `g_cc - g_Kᵀ G_KK⁻¹ g_K` of the
/// Gram matrix over the columns `K` before it. Forming the Gram matrix and its Cholesky
/// factor perturbs each entry by at most `(rows + columns) ε` times the largest squared
/// column norm, which moves the Schur complement by at most that times
/// `(1 + ‖G_KK⁻¹ g_K‖₁)²`: the bound taken off.
pub fn clearly_independent_by_gram(gram: &DMatrix<f64>, rows: usize) -> Option<Vec<usize>> {
    let n = gram.nrows();
    let top = (0..n).map(|c| gram[(c, c)]).fold(0.0, f64::max);
    let entry_error = 4.0 * (rows + n) as f64 * f64::EPSILON * top;
    let mut factor = DMatrix::<f64>::zeros(n, n);
    let mut kept: Vec<usize> = Vec::new();
    for c in 0..n {
        let gcc = gram[(c, c)];
        if gcc == 0.0 {
            continue;
        }
        let k = kept.len();
        let y = forward_solve(&factor, k, |i| gram[(kept[i], c)]);
        let coef = backward_solve(&factor, &y);
        let d = gcc - y.iter().map(|v| v * v).sum::<f64>();
        let spread = 1.0 + coef.iter().map(|v| v.abs()).sum::<f64>();
        if d - entry_error * spread * spread < CLEAR_RESIDUAL_SQUARED * gcc {
            return None;
        }
        for (i, &v) in y.iter().enumerate() {
            factor[(k, i)] = v;
        }
        factor[(k, k)] = d.sqrt();
        kept.push(c);
    }
    Some(kept)
}

/// `y = L⁻¹ g` for the lower-triangular leading `k × k` block `L` of `factor`.
fn forward_solve(factor: &DMatrix<f64>, k: usize, g: impl Fn(usize) -> f64) -> Vec<f64> {
    let mut y = vec![0.0; k];
    for i in 0..k {
        let dot: f64 = (0..i).map(|j| factor[(i, j)] * y[j]).sum();
        y[i] = (g(i) - dot) / factor[(i, i)];
    }
    y
}

/// `x = L⁻ᵀ y` for the lower-triangular leading `y.len()` square block `L` of `factor`.
fn backward_solve(factor: &DMatrix<f64>, y: &[f64]) -> Vec<f64> {
    let k = y.len();
    let mut x = y.to_vec();
    for i in (0..k).rev() {
        let dot: f64 = (i + 1..k).map(|j| factor[(j, i)] * x[j]).sum();
        x[i] = (y[i] - dot) / factor[(i, i)];
    }
    x
}

/// The Gram–Schmidt pass of [`exactly_independent_columns`], with reorthogonalisation.
fn gram_schmidt_independent(jac: &DMatrix<f64>) -> Vec<usize> {
    let mut basis: Vec<nalgebra::DVector<f64>> = Vec::new();
    let mut chosen = Vec::new();
    for c in 0..jac.ncols() {
        let mut v = jac.column(c).into_owned();
        let norm0 = v.norm();
        if norm0 == 0.0 {
            continue;
        }
        for _ in 0..2 {
            for b in &basis {
                let p = b.dot(&v);
                v.axpy(-p, b, 1.0);
            }
        }
        let n = v.norm();
        if n > 1e-10 * norm0 {
            basis.push(v / n);
            chosen.push(c);
        }
    }
    chosen
}

/// Candidate parameters: those the model uses and whose group is not fixed, in the
/// priority order used to choose between redundant ones.
pub fn candidates(layout: &Layout, fixed: &[Group]) -> Vec<usize> {
    let mut c: Vec<usize> = (0..layout.len())
        .filter(|&j| layout.params()[j].modelled && !fixed.contains(&layout.params()[j].group))
        .collect();
    // The spec's priority: a tracker's target (a fact of the cell, like its setup) comes
    // before the DH table, so the nominal arm with its setup and target fitted is the
    // tracker's "before".
    c.sort_by_key(|&j| (layout.params()[j].spec.priority, j));
    c
}

/// Wide random poses within the joint limits (wrist limits clipped to one turn), spread
/// over the layout's sessions; used for the structural analysis.
pub fn random_poses(limits: &[(f64, f64)], sessions: usize, count: usize, seed: u64) -> Vec<Point> {
    let mut rng = Rng::new(seed);
    (0..count)
        .map(|i| Point {
            q: limits
                .iter()
                .map(|&(lo, hi)| {
                    let lo = lo.max(-std::f64::consts::PI);
                    let hi = hi.min(std::f64::consts::PI);
                    rng.range(lo, hi)
                })
                .collect(),
            reading: Reading::Length(0.0),
            session: i % sessions.max(1),
            xyz: None,
            group: 0,
        })
        .collect()
}

/// Normalised Jacobian of `model` at `x` over `cols`.
pub fn normalised_jacobian(
    model: &MeasurementModel<'_>,
    x: &[f64],
    cols: &[usize],
) -> DMatrix<f64> {
    let mut r = vec![0.0; model.len()];
    let mut jac = DMatrix::zeros(model.len(), cols.len());
    model.jacobian(x, cols, &vec![1.0; cols.len()], &mut r, &mut jac);
    normalise_columns(&mut jac);
    jac
}

/// Structural analysis at `x` with random poses: the analysis over all candidates (its
/// condition number is that of the chosen set) and the chosen free parameters
/// (full-vector indices, in candidate order). Parameters in `keep` are considered first.
pub fn structural(
    layout: &Layout,
    x: &[f64],
    limits: &[(f64, f64)],
    fixed: &[Group],
    keep: &[usize],
    seed: u64,
) -> (Analysis, Vec<usize>) {
    let mut cand = candidates(layout, fixed);
    // Parameters already free stay first, so a re-selection only ever adds to them.
    cand.sort_by_key(|j| !keep.contains(j));
    // Ten residual rows per candidate: a tracker's pose gives three or six.
    let rows = layout.measurement().rows();
    let count = (10 * cand.len().max(8)).div_ceil(rows);
    let poses = random_poses(limits, layout.sessions(), count, seed);
    let model = MeasurementModel::new(layout, &poses);
    let jac = normalised_jacobian(&model, x, &cand);
    let names: Vec<String> = cand
        .iter()
        .map(|&j| layout.params()[j].name.clone())
        .collect();
    let mut analysis = analyse(&jac, &names);
    let chosen = independent_columns(&jac, RANK_TOLERANCE);
    let chosen_jac = DMatrix::from_fn(jac.nrows(), chosen.len(), |i, j| jac[(i, chosen[j])]);
    analysis.condition_number = analyse(&chosen_jac, &[]).condition_number;
    analysis.pinned = pinned_equivalents(&jac, &chosen, &names);
    (analysis, chosen.iter().map(|&c| cand[c]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::rng::Rng;

    /// Seeded normal entries, `rows × cols`.
    fn random(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = Rng::new(seed);
        DMatrix::from_fn(rows, cols, |_, _| rng.normal())
    }

    #[test]
    fn the_cholesky_shortcut_keeps_what_gram_schmidt_keeps() {
        // Independent columns, and a zero column: both keep all but the zero one.
        let mut a = random(200, 12, 1);
        a.column_mut(4).fill(0.0);
        normalise_columns(&mut a);
        assert_eq!(clearly_independent(&a), Some(gram_schmidt_independent(&a)));
        assert_eq!(exactly_independent_columns(&a).len(), 11);
        // A column that is a combination of two earlier ones (to rounding), and one that
        // is nearly so: the shortcut declines and the Gram–Schmidt pass decides.
        let mut b = random(200, 8, 2);
        let sum = b.column(1) * 0.6 - b.column(3) * 0.8;
        b.set_column(5, &sum);
        let near = b.column(0) + random(200, 1, 5).column(0) * 1e-6;
        b.set_column(7, &near);
        normalise_columns(&mut b);
        assert_eq!(clearly_independent(&b), None);
        assert_eq!(exactly_independent_columns(&b), vec![0, 1, 2, 3, 4, 6, 7]);
    }

    #[test]
    fn a_span_solved_by_qr_agrees_with_the_svd() {
        let a = random(300, 10, 3);
        let cols = [0, 2, 3, 5, 7];
        let span = Span::of(&a, &cols);
        assert!(matches!(span.solver, SpanSolver::Qr(..)));
        let basis = span.basis.clone();
        let svd = basis.clone().svd(true, true);
        for c in [1, 4, 9, 2] {
            let (coef, residual) = span.express(&a, c);
            let col = a.column(c).into_owned();
            let want = svd.solve(&col, 1e-12).unwrap();
            assert!((&coef - &want).norm() < 1e-12 * (1.0 + want.norm()), "{c}");
            let left = (&basis * &want - &col).norm();
            assert!((residual - left).abs() < 1e-12 * (1.0 + left), "{c}");
        }
        // A basis with two equal columns is left to the SVD.
        let mut d = a.clone();
        let copy = d.column(0).into_owned();
        d.set_column(2, &copy);
        let span = Span::of(&d, &cols);
        assert!(matches!(span.solver, SpanSolver::Svd(_)));
        let (_, residual) = span.express(&d, 0);
        assert!(residual < 1e-12);
    }

    #[test]
    fn an_exactly_unidentifiable_subspace_is_reported_in_one_basis_whatever_the_svd_gives() {
        // Column 2 repeats column 0 and column 5 is twice column 3: a two-dimensional null
        // space, spanned by e0 - e2 and 2 e3 - e5.
        let mut a = random(60, 6, 6);
        let c0 = a.column(0).into_owned();
        a.set_column(2, &c0);
        let c3 = a.column(3).into_owned() * 2.0;
        a.set_column(5, &c3);
        let names: Vec<String> = (0..6).map(|i| format!("p{i}")).collect();
        let found = analyse(&a, &names).unidentifiable;
        assert_eq!(found.len(), 2);
        let (h, f) = (0.5f64.sqrt(), 0.2f64.sqrt());
        let want = [[("p0", h), ("p2", -h)], [("p3", 2.0 * f), ("p5", -f)]];
        for (got, want) in found.iter().zip(&want) {
            assert!(got.relative_singular_value < 1e-12);
            assert_eq!(got.terms.len(), 2, "{got:?}");
            // Up to the sign of the whole combination.
            let sign = got
                .terms
                .iter()
                .find(|t| t.0 == want[0].0)
                .map_or(0.0, |t| t.1.signum());
            for (wn, wv) in want {
                let v = got.terms.iter().find(|t| t.0 == *wn).map(|t| t.1 * sign);
                assert!(v.is_some_and(|v| (v - wv).abs() < 1e-9), "{got:?}");
            }
        }
        // Any other basis of the same span comes out the same.
        let u = vec![h, 0.0, -h, 0.0, 0.0, 0.0];
        let w = vec![0.0, 0.0, 0.0, 2.0 * f, 0.0, -f];
        let turn =
            |c: f64, s: f64| -> Vec<f64> { u.iter().zip(&w).map(|(x, y)| c * x + s * y).collect() };
        let plain = canonical_basis(vec![u.clone(), w.clone()]);
        let rotated = canonical_basis(vec![turn(0.6, 0.8), turn(-0.8, 0.6)]);
        for (p, q) in plain.iter().zip(&rotated) {
            for (x, y) in p.iter().zip(q) {
                assert!((x - y).abs() < 1e-12, "{plain:?} {rotated:?}");
            }
        }
    }

    #[test]
    fn a_reduced_matrix_keeps_the_singular_values() {
        let a = random(120, 7, 4);
        let full = analyse(&a, &vec![String::new(); 7]);
        let small = reduced(a.clone());
        assert_eq!(small.shape(), (7, 7));
        let red = analyse(&small, &vec![String::new(); 7]);
        for (x, y) in full.singular_values.iter().zip(&red.singular_values) {
            assert!((x - y).abs() < 1e-13, "{x} {y}");
        }
        assert!((full.condition_number - red.condition_number).abs() < 1e-10);
    }
}

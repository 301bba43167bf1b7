//! The data side of identifiability: which of the structurally free parameters a
//! particular set of training points can tell apart.

use super::identify;
use super::residual::CableModel;

/// Least share of a newly freed parameter's (unit) data column that must lie outside the
/// span of the parameters already free, for the data to tell it apart from them.
const NEW_PARAMETER_VISIBILITY: f64 = 3e-3;

/// `candidates` without the parameters beyond `free` that the training data cannot tell
/// apart from `free`.
pub fn seen_by_data(
    model: &CableModel<'_>,
    x: &[f64],
    free: &[usize],
    candidates: &[usize],
) -> Vec<usize> {
    let jac = identify::normalised_jacobian(model, x, candidates);
    let old: Vec<usize> = (0..candidates.len())
        .filter(|&k| free.contains(&candidates[k]))
        .collect();
    let basis = nalgebra::DMatrix::from_fn(jac.nrows(), old.len(), |i, j| jac[(i, old[j])]);
    let svd = basis.clone().svd(true, true);
    candidates
        .iter()
        .enumerate()
        .filter(|&(k, c)| {
            if free.contains(c) {
                return true;
            }
            let col = jac.column(k).into_owned();
            let fit = svd.solve(&col, 1e-12).map(|b| &basis * b);
            fit.is_ok_and(|f| (col - f).norm() >= NEW_PARAMETER_VISIBILITY)
        })
        .map(|(_, &c)| c)
        .collect()
}

/// The subset of `cols` that the points of `model` can identify at `x`.
pub fn data_identifiable(model: &CableModel<'_>, x: &[f64], cols: &[usize]) -> Vec<usize> {
    if cols.is_empty() || model.is_empty() {
        return cols.to_vec();
    }
    let jac = identify::normalised_jacobian(model, x, cols);
    identify::exactly_independent_columns(&jac)
        .into_iter()
        .map(|c| cols[c])
        .collect()
}

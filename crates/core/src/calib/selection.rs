//! The data side of identifiability: which of the structurally free parameters a
//! particular set of training points can tell apart.

use super::identify;
use super::residual::MeasurementModel;
use super::solve::rows::RowModel;

/// Least share of a newly freed parameter's (unit) data column that must lie outside the
/// span of the parameters already free, for the data to tell it apart from them.
const NEW_PARAMETER_VISIBILITY: f64 = 3e-3;

/// The subset of `cols` that the points of `model` can identify at `x`: those
/// [`identify::exactly_independent_columns`] keeps of the normalised Jacobian. The common
/// case, every column clearly independent, is recognised from the normal equations, which
/// a tracker sums by blocks without forming the whole Jacobian.
pub fn data_identifiable(model: &MeasurementModel<'_>, x: &[f64], cols: &[usize]) -> Vec<usize> {
    if cols.is_empty() || model.is_empty() {
        return cols.to_vec();
    }
    let mut r = vec![0.0; model.len()];
    let normal = model.normal_equations(x, cols, &vec![1.0; cols.len()], &mut r);
    let gram = identify::normalised_gram(normal.gram);
    identify::clearly_independent_by_gram(&gram, model.len())
        .unwrap_or_else(|| {
            let jac = identify::normalised_jacobian(model, x, cols);
            identify::exactly_independent_columns(&jac)
        })
        .into_iter()
        .map(|c| cols[c])
        .collect()
}

/// Of `candidates` (a re-selection at `x` that keeps `free` first), those the training data
/// can identify and, beyond `free`, tell apart from `free`.
pub fn refined(
    model: &MeasurementModel<'_>,
    x: &[f64],
    free: &[usize],
    candidates: &[usize],
) -> Vec<usize> {
    if candidates.is_empty() || model.is_empty() {
        return candidates.to_vec();
    }
    let jac = identify::normalised_jacobian(model, x, candidates);
    let kept = identify::exactly_independent_columns(&jac);
    let old: Vec<usize> = kept
        .iter()
        .copied()
        .filter(|&k| free.contains(&candidates[k]))
        .collect();
    let span = identify::Span::of(&jac, &old);
    kept.into_iter()
        .filter(|&k| {
            free.contains(&candidates[k]) || span.express(&jac, k).1 >= NEW_PARAMETER_VISIBILITY
        })
        .map(|k| candidates[k])
        .collect()
}

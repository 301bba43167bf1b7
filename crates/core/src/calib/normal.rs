//! The normal equations of a least-squares problem, `JᵀJ` and `Jᵀr`, formed without a
//! transposed copy of the Jacobian, by blocks that can be summed in a fixed order: a long
//! Jacobian need never be held whole (see the `Add` of [`Normal`]).

use nalgebra::{DMatrix, DVector};

/// `JᵀJ` and `Jᵀr` of a Jacobian `J` and residuals `r`.
#[derive(Debug, Clone, PartialEq)]
pub struct Normal {
    pub gram: DMatrix<f64>,
    pub a_t_r: DVector<f64>,
}

impl Normal {
    /// The normal equations of `jac` and `r`.
    pub fn of(jac: &DMatrix<f64>, r: &[f64]) -> Normal {
        Normal {
            gram: gram_of(jac),
            a_t_r: transpose_times(jac, r),
        }
    }

    /// The normal equations of all columns of `jac` but the last, with the last as the
    /// residuals: one matrix product gives both parts. `jac` has at least that one column.
    pub fn of_augmented(jac: &DMatrix<f64>) -> Normal {
        let n = jac.ncols().saturating_sub(1);
        let full = gram_of(jac);
        Normal {
            gram: full.view((0, 0), (n, n)).into_owned(),
            a_t_r: full.view((0, n), (n, 1)).column(0).into_owned(),
        }
    }
}

/// The normal equations of the rows of both (over the same columns): their sum.
impl std::ops::Add<&Normal> for Normal {
    type Output = Normal;

    fn add(mut self, other: &Normal) -> Normal {
        self.gram += &other.gram;
        self.a_t_r += &other.a_t_r;
        self
    }
}

/// Least dimension for which [`gram_of`] reads `aᵀ` through a view. nalgebra multiplies
/// matrices of up to five rows or columns by matrix–vector products that misread a view
/// with swapped strides, so smaller ones are transposed into a copy.
const VIEWED_GRAM_MIN: usize = 16;

/// `aᵀ a`, with `aᵀ` read through a view with swapped strides, which the matrix product
/// packs anyway, instead of a transposed copy: the same sums in the same order.
pub fn gram_of(a: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, n) = a.shape();
    if n < VIEWED_GRAM_MIN || m < VIEWED_GRAM_MIN {
        return a.transpose() * a;
    }
    let a_t = nalgebra::DMatrixView::from_slice_with_strides(a.as_slice(), n, m, m, 1);
    a_t * a
}

/// `aᵀ r`, each entry summed in row order as a matrix–vector product of the transposed
/// copy would: the same figures without the copy. Eight columns go at once, so that their
/// sums are independent chains the processor can interleave.
pub fn transpose_times(a: &DMatrix<f64>, r: &[f64]) -> DVector<f64> {
    const LANES: usize = 8;
    let (m, n) = a.shape();
    let data = a.as_slice();
    let mut out = DVector::zeros(n);
    for first in (0..n).step_by(LANES) {
        let width = LANES.min(n - first);
        let mut acc = [0.0; LANES];
        for (k, v) in acc.iter_mut().enumerate().take(width) {
            *v = data[(first + k) * m] * r[0];
        }
        for (j, &rj) in r.iter().enumerate().take(m).skip(1) {
            for (k, v) in acc.iter_mut().enumerate().take(width) {
                *v += data[(first + k) * m + j] * rj;
            }
        }
        out.as_mut_slice()[first..first + width].copy_from_slice(&acc[..width]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_model::rng::Rng;

    fn random(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = Rng::new(seed);
        DMatrix::from_fn(rows, cols, |_, j| rng.normal() * (1.0 + j as f64))
    }

    #[test]
    fn the_viewed_normal_matrix_is_the_plain_product_bit_for_bit() {
        for (rows, cols) in [(40, 5), (300, 40), (300, 41), (33, 17), (16, 16)] {
            let a = random(rows, cols, 7);
            let r: Vec<f64> = (0..rows).map(|i| (i as f64 * 0.3).sin()).collect();
            let a_t = a.transpose();
            assert_eq!(gram_of(&a), &a_t * &a, "{rows}x{cols}");
            assert_eq!(
                transpose_times(&a, &r),
                &a_t * DVector::from_column_slice(&r),
                "{rows}x{cols}"
            );
        }
    }

    #[test]
    fn blocks_of_rows_sum_to_the_normal_equations_of_all() {
        let a = random(200, 30, 8);
        let r: Vec<f64> = (0..200).map(|i| (i as f64 * 0.7).cos()).collect();
        let whole = Normal::of(&a, &r);
        let mut augmented = a.clone().insert_column(30, 0.0);
        augmented.column_mut(30).copy_from_slice(&r);
        let top = Normal::of_augmented(&augmented.rows(0, 120).into_owned());
        let bottom = Normal::of(&a.rows(120, 80).into_owned(), &r[120..]);
        let summed = top + &bottom;
        assert!((&summed.gram - &whole.gram).norm() < 1e-12 * whole.gram.norm());
        assert!((&summed.a_t_r - &whole.a_t_r).norm() < 1e-12 * whole.a_t_r.norm());
    }
}

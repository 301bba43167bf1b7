//! The search space that derivative-free methods move in.
//!
//! A point `w` maps to solver units `z = T w` of the free parameters and from there to a
//! full parameter vector. With `Coordinates::Whitened` (the default) `T = sqrt(N) V S^-1`
//! from the SVD of the scaled Jacobian at the start point, so that near the optimum the
//! cost is an isotropic bowl in `w` whose unit is one millimetre of RMSE; this is a linear
//! change of the decision variables only, and without it a random-direction search cannot
//! move along the weakly excited directions of a poorly spread data set. `Raw` uses the
//! solver units directly. Bounds are a box on the physical parameters (equation 18);
//! projection clips in parameter space and maps back.

use super::apply;
use super::rows::RowModel;
use nalgebra::{DMatrix, DVector};

/// Coordinates of the search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coordinates {
    Whitened,
    Raw,
}

/// A bounded search space over the free parameters of a row model.
#[derive(Debug, Clone)]
pub struct SearchSpace<'a> {
    model: &'a dyn RowModel,
    x0: Vec<f64>,
    cols: Vec<usize>,
    scale: Vec<f64>,
    to_z: DMatrix<f64>,
    from_z: DMatrix<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl<'a> SearchSpace<'a> {
    /// `lo`/`hi` bound each free parameter in solver units relative to `x0`.
    pub fn new(
        model: &'a dyn RowModel,
        x0: &[f64],
        cols: &[usize],
        scale: &[f64],
        lo: Vec<f64>,
        hi: Vec<f64>,
        coords: Coordinates,
    ) -> Self {
        let k = cols.len();
        let (to_z, from_z) = match coords {
            Coordinates::Raw => (DMatrix::identity(k, k), DMatrix::identity(k, k)),
            Coordinates::Whitened => whitening(model, x0, cols, scale),
        };
        SearchSpace {
            model,
            x0: x0.to_vec(),
            cols: cols.to_vec(),
            scale: scale.to_vec(),
            to_z,
            from_z,
            lo,
            hi,
        }
    }

    /// Dimension of the search.
    pub fn dim(&self) -> usize {
        self.to_z.ncols()
    }

    /// Full parameter vector of `w`.
    pub fn params(&self, w: &[f64]) -> Vec<f64> {
        let z = &self.to_z * DVector::from_column_slice(w);
        apply(&self.x0, &self.cols, &self.scale, z.as_slice())
    }

    /// Objective (equation 5): mean squared residual row, mm^2.
    pub fn cost(&self, w: &[f64]) -> f64 {
        let c = self.model.cost(&self.params(w));
        if c.is_finite() { c } else { f64::MAX }
    }

    /// Projection onto the bounds (equations 17–18).
    pub fn project(&self, w: &[f64]) -> Vec<f64> {
        let mut z = &self.to_z * DVector::from_column_slice(w);
        let mut clipped = false;
        for i in 0..z.len() {
            let v = z[i].clamp(self.lo[i], self.hi[i]);
            clipped |= v != z[i];
            z[i] = v;
        }
        if !clipped {
            return w.to_vec();
        }
        (&self.from_z * z).iter().copied().collect()
    }
}

/// Least RMSE change (mm) per solver unit that whitening assumes for any direction.
const WEAKEST_GAIN: f64 = 0.01;

fn whitening(
    model: &dyn RowModel,
    x0: &[f64],
    cols: &[usize],
    scale: &[f64],
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = model.len();
    let k = cols.len();
    let mut r = vec![0.0; n];
    let mut jac = DMatrix::zeros(n, k);
    model.jacobian(x0, cols, scale, &mut r, &mut jac);
    let svd = jac.svd(false, true);
    let v_t = svd.v_t.expect("V");
    let s = svd.singular_values;
    let smax = s.max();
    let keep: Vec<usize> = (0..s.len()).filter(|&i| s[i] > 1e-9 * smax).collect();
    let root_n = (n.max(1) as f64).sqrt();
    // Directions the data barely sees are stretched only up to WEAKEST_GAIN mm of RMSE per
    // solver unit, so one unit of w never means more than 1/WEAKEST_GAIN mm or mrad.
    let floor = root_n * WEAKEST_GAIN;
    let mut to_z = DMatrix::zeros(k, keep.len());
    let mut from_z = DMatrix::zeros(keep.len(), k);
    for (c, &i) in keep.iter().enumerate() {
        let sigma = (s[i] * s[i] + floor * floor).sqrt();
        for d in 0..k {
            to_z[(d, c)] = v_t[(i, d)] * root_n / sigma;
            from_z[(c, d)] = v_t[(i, d)] * sigma / root_n;
        }
    }
    (to_z, from_z)
}

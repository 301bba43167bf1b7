//! The measurement model as the identification methods see it: the adapter from the
//! calibration problem to [`RowModel`].

use super::MeasurementModel;
use crate::calib::normal::Normal;
use crate::calib::solve::rows::RowModel;
use nalgebra::{DMatrixViewMut, Vector3};

impl RowModel for MeasurementModel<'_> {
    fn len(&self) -> usize {
        MeasurementModel::len(self)
    }
    fn rows(&self) -> usize {
        MeasurementModel::rows(self)
    }
    fn parameters(&self) -> usize {
        self.layout.len()
    }
    fn point_input(&self, i: usize) -> &[f64] {
        &self.points[i].q
    }
    fn si_units(&self, cols: &[usize]) -> Vec<f64> {
        self.layout.si_scale(cols)
    }
    fn residuals(&self, x: &[f64], out: &mut [f64]) {
        MeasurementModel::residuals(self, x, out)
    }
    fn residuals_of(&self, x: &[f64], idx: &[usize], out: &mut [f64]) {
        MeasurementModel::residuals_of(self, x, idx, out)
    }
    fn residual_at(&self, x: &[f64], i: usize) -> f64 {
        MeasurementModel::residual_at(self, x, i)
    }
    fn gradient(&self, x: &[f64], i: usize, grad: &mut [f64]) -> f64 {
        MeasurementModel::gradient(self, x, i, grad)
    }
    fn point_gradient(&self, x: &[f64], i: usize, grad: &mut [[f64; 6]]) -> [f64; 6] {
        MeasurementModel::point_gradient(self, x, i, grad)
    }
    fn cost(&self, x: &[f64]) -> f64 {
        MeasurementModel::cost(self, x)
    }
    fn cost_of(&self, r: &[f64]) -> f64 {
        MeasurementModel::cost_of(self, r)
    }
    fn jacobian_into(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
        jac: &mut DMatrixViewMut<'_, f64>,
    ) {
        MeasurementModel::jacobian_into(self, x, cols, scale, residuals, jac)
    }
    fn normal_equations(
        &self,
        x: &[f64],
        cols: &[usize],
        scale: &[f64],
        residuals: &mut [f64],
    ) -> Normal {
        MeasurementModel::normal_equations(self, x, cols, scale, residuals)
    }
    fn directions_with(
        &self,
        x: &[f64],
        extra: &dyn Fn(&[f64]) -> Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<f64>) {
        MeasurementModel::directions_with(self, x, extra)
    }
}

//! Accuracy metrics of equation (25) on residuals, in mm: of cable lengths, or of the
//! distances between measured and modelled tracker positions; orientation errors in degrees.

use crate::calib::params::Measurement;
use serde::Serialize;

/// RMSE, the paper's "STD" (mean absolute residual, as equation 25 defines it), the true
/// standard deviation of the residuals, and the largest absolute residual.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Metrics {
    pub rmse: f64,
    pub std_paper: f64,
    pub std: f64,
    pub max: f64,
}

/// One error per point from unweighted residual rows: the cable-length residual itself
/// (signed), or a tracker point's 3-D position distance.
pub fn point_errors(measurement: Measurement, rows: &[f64]) -> Vec<f64> {
    rows.chunks(measurement.rows())
        .map(|c| measurement.point_error(c))
        .collect()
}

/// The orientation error (degrees) of one `pose` point's six unweighted rows: the angle
/// whose sine their last three have as length.
pub fn orientation_error_deg(rows: &[f64]) -> f64 {
    let s = (rows[3] * rows[3] + rows[4] * rows[4] + rows[5] * rows[5]).sqrt();
    s.min(1.0).asin().to_degrees()
}

impl Metrics {
    /// Metrics of a residual vector; `None` when it is empty.
    pub fn of(residuals: &[f64]) -> Option<Metrics> {
        if residuals.is_empty() {
            return None;
        }
        let n = residuals.len() as f64;
        let mean = residuals.iter().sum::<f64>() / n;
        let ms = residuals.iter().map(|r| r * r).sum::<f64>() / n;
        let var = residuals.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
        Some(Metrics {
            rmse: ms.sqrt(),
            std_paper: residuals.iter().map(|r| r.abs()).sum::<f64>() / n,
            std: var.sqrt(),
            max: residuals.iter().fold(0.0, |m, r| m.max(r.abs())),
        })
    }

    /// Metrics of unweighted residual rows of `measurement` (see
    /// [`crate::calib::residual::MeasurementModel::unweighted`]): the rows themselves for a
    /// cable, the length of each point's position error for a tracker.
    pub fn of_rows(measurement: Measurement, rows: &[f64]) -> Option<Metrics> {
        // For a tracker, of the sizes: RMSE and MAX of the distances, their mean as the
        // paper's STD.
        Metrics::of(&point_errors(measurement, rows))
    }

    /// Orientation metrics (degrees) of unweighted `pose` rows: the angle of each point's
    /// orientation error. `None` for the other measurements.
    pub fn orientation_of_rows(measurement: Measurement, rows: &[f64]) -> Option<Metrics> {
        if !measurement.reads_turn() {
            return None;
        }
        let angles: Vec<f64> = rows.chunks(6).map(orientation_error_deg).collect();
        Metrics::of(&angles)
    }

    /// Element-wise mean of several metrics.
    pub fn mean(all: &[Metrics]) -> Option<Metrics> {
        if all.is_empty() {
            return None;
        }
        let n = all.len() as f64;
        let sum = |f: fn(&Metrics) -> f64| all.iter().map(f).sum::<f64>() / n;
        Some(Metrics {
            rmse: sum(|m| m.rmse),
            std_paper: sum(|m| m.std_paper),
            std: sum(|m| m.std),
            max: sum(|m| m.max),
        })
    }
}

/// Sample standard deviation of a list of values (0 for fewer than two).
pub fn spread(values: &[f64]) -> f64 {
    if values.len() < 2 {
        return 0.0;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equation_25_on_a_known_vector() {
        let m = Metrics::of(&[1.0, -1.0, 2.0, -2.0]).unwrap();
        assert!((m.rmse - 2.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(m.std_paper, 1.5);
        assert!((m.std - 2.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(m.max, 2.0);
        let biased = Metrics::of(&[1.0, 1.0]).unwrap();
        assert_eq!((biased.rmse, biased.std), (1.0, 0.0));
        assert!(Metrics::of(&[]).is_none());
    }
}

//! The errors of every series at the held-out points of every fold (the training points
//! when nothing was held out): what the plots and the scene of `--report` show.

use crate::calib::metrics::point_errors;
use crate::calib::pipeline::Calibration;

/// One error per point of one series: the signed cable-length residual, or a tracker's
/// 3-D position distance.
pub(super) struct Series {
    pub(super) name: String,
    pub(super) errors: Vec<f64>,
}

/// The held-out points of every fold (or the training points when none were held out):
/// the nominal robot's errors there, then every method's.
pub(super) struct HeldOut {
    /// What the points are, for titles.
    pub(super) set: String,
    /// Indices into the dataset, one per error of every series.
    pub(super) points: Vec<usize>,
    /// `before`, then the methods in their order.
    pub(super) series: Vec<Series>,
}

impl HeldOut {
    /// The nominal robot's series.
    pub(super) fn before(&self) -> &Series {
        &self.series[0]
    }

    /// The first method's series (the result's).
    pub(super) fn first(&self) -> &Series {
        &self.series[1]
    }
}

/// The pooled points of [`HeldOut`].
pub(super) fn held_out(cal: &Calibration) -> HeldOut {
    let m = cal.layout.measurement();
    let test = cal.folds.iter().any(|f| !f.test.is_empty());
    let names = std::iter::once("before").chain(cal.folds[0].runs.iter().map(|r| r.method.name()));
    let mut out = HeldOut {
        set: match (test, cal.folds.len()) {
            (false, _) => "training points".into(),
            (true, 1) => "held-out points".into(),
            (true, n) => format!("held-out points of {n} folds"),
        },
        points: Vec::new(),
        series: names
            .map(|name| Series {
                name: name.into(),
                errors: Vec::new(),
            })
            .collect(),
    };
    for f in &cal.folds {
        let (points, before) = match test {
            true => (&f.test, &f.before_test_residuals),
            false => (&f.train, &f.before_train_residuals),
        };
        out.points.extend(points);
        out.series[0].errors.extend(point_errors(m, before));
        for (s, run) in out.series[1..].iter_mut().zip(&f.runs) {
            let rows = if test {
                &run.test_residuals
            } else {
                &run.train_residuals
            };
            s.errors.extend(point_errors(m, rows));
        }
    }
    out
}

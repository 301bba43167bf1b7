//! Means and spreads of every method's metrics over the folds of a calibration.

use crate::calib::method::Method;
use crate::calib::metrics::{Metrics, spread};
use crate::calib::pipeline::{Calibration, MethodRun, SplitMetrics};

/// Means over folds of one method (or of "before").
#[derive(Debug, Clone, PartialEq)]
pub struct MethodSummary {
    pub method: Option<Method>,
    pub train: Metrics,
    pub test: Option<Metrics>,
    /// Sample standard deviation over folds of the test RMSE (train RMSE without a test set).
    pub rmse_spread: f64,
    pub seconds: f64,
    pub iterations: f64,
    pub iterations_to_converge: f64,
    /// Metrics over every held-out point of every fold together.
    pub pooled_test: Option<Metrics>,
    /// Folds in which the test RMSE is worse than the nominal robot's ("before").
    pub folds_worse_than_before: usize,
    /// Orientation metrics of a pose calibration (degrees): mean test, and pooled test.
    pub orientation_test: Option<Metrics>,
    pub orientation_pooled: Option<Metrics>,
}

/// Summary of a calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub before: MethodSummary,
    pub methods: Vec<MethodSummary>,
}

fn mean_of(all: &[SplitMetrics]) -> (Metrics, Option<Metrics>, f64) {
    let train: Vec<Metrics> = all.iter().map(|m| m.train).collect();
    let test: Vec<Metrics> = all.iter().filter_map(|m| m.test).collect();
    let rmses: Vec<f64> = if test.is_empty() {
        train.iter().map(|m| m.rmse).collect()
    } else {
        test.iter().map(|m| m.rmse).collect()
    };
    (
        Metrics::mean(&train).unwrap_or_default(),
        Metrics::mean(&test),
        spread(&rmses),
    )
}

/// Summarises a calibration over its folds.
pub fn summarise(cal: &Calibration) -> Summary {
    let befores: Vec<SplitMetrics> = cal.folds.iter().map(|f| f.before).collect();
    let (train, test, rmse_spread) = mean_of(&befores);
    let m = cal.layout.measurement();
    let before_rows = gathered(cal.folds.iter().map(|f| &f.before_test_residuals));
    let before = MethodSummary {
        method: None,
        train,
        test,
        rmse_spread,
        seconds: 0.0,
        iterations: 0.0,
        iterations_to_converge: 0.0,
        pooled_test: Metrics::of_rows(m, &before_rows),
        folds_worse_than_before: 0,
        orientation_test: orientation_of(&befores),
        orientation_pooled: Metrics::orientation_of_rows(m, &before_rows),
    };
    let n_methods = cal.folds.first().map_or(0, |f| f.runs.len());
    let methods = (0..n_methods).map(|k| method_summary(cal, k)).collect();
    Summary { before, methods }
}

/// Every row of every list, in order.
fn gathered<'a>(lists: impl Iterator<Item = &'a Vec<f64>>) -> Vec<f64> {
    lists.flat_map(|v| v.iter().copied()).collect()
}

/// The mean orientation metrics of the splits that have them.
fn orientation_of(all: &[SplitMetrics]) -> Option<Metrics> {
    let t: Vec<Metrics> = all.iter().filter_map(|s| s.orientation?.1).collect();
    Metrics::mean(&t)
}

/// Method `k` over the folds of `cal`.
fn method_summary(cal: &Calibration, k: usize) -> MethodSummary {
    let m = cal.layout.measurement();
    let runs: Vec<_> = cal.folds.iter().map(|f| &f.runs[k]).collect();
    let n = runs.len() as f64;
    let after: Vec<SplitMetrics> = runs.iter().map(|r| r.after).collect();
    let (train, test, rmse_spread) = mean_of(&after);
    let rows = gathered(runs.iter().map(|r| &r.test_residuals));
    let mean = |f: &dyn Fn(&MethodRun) -> f64| runs.iter().map(|r| f(r)).sum::<f64>() / n;
    MethodSummary {
        method: Some(runs[0].method),
        train,
        test,
        rmse_spread,
        seconds: mean(&|r| r.seconds),
        iterations: mean(&|r| r.iterations as f64),
        iterations_to_converge: mean(&|r| r.iterations_to_converge as f64),
        pooled_test: Metrics::of_rows(m, &rows),
        orientation_test: orientation_of(&after),
        orientation_pooled: Metrics::orientation_of_rows(m, &rows),
        folds_worse_than_before: cal
            .folds
            .iter()
            .filter(|f| match (f.runs[k].after.test, f.before.test) {
                (Some(a), Some(b)) => a.rmse > b.rmse,
                _ => false,
            })
            .count(),
    }
}

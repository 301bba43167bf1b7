//! The one line a run ends with: what was calibrated, how the first method did against the
//! nominal robot on the points it did not train on, what was written and whether warnings
//! came before it.

use super::summary::{MethodSummary, Summary};
use crate::calib::metrics::Metrics;
use crate::calib::pipeline::Calibration;

/// The figure a summary line quotes: pooled held-out points when there are several folds,
/// else the held-out points, else the training points; with what it is.
fn quoted(m: &MethodSummary) -> (Metrics, &'static str) {
    match (m.pooled_test, m.test) {
        (Some(p), _) => (p, "held out, pooled"),
        (None, Some(t)) => (t, "held out"),
        (None, None) => (m.train, "training points"),
    }
}

/// `calibrate: lm (dh): RMSE 6.7400 -> 0.0047 mm (held out, pooled over 20 folds, none
/// worse than before); wrote calibrated.toml; 1 warning above`.
pub fn closing_line(
    cal: &Calibration,
    summary: &Summary,
    written: &[String],
    warned: usize,
) -> String {
    let Some(first) = summary.methods.first() else {
        return "calibrate: no method ran".to_string();
    };
    let name = first.method.map_or("?", |m| m.name());
    let model = cal.folds[0].candidate.describe(cal.layout.model());
    let (before, _) = quoted(&summary.before);
    let (after, what) = quoted(first);
    let folds = cal.folds.len();
    let mut line = format!(
        "calibrate: {name} ({model}): RMSE {:.4} -> {:.4} mm ({what}",
        before.rmse, after.rmse
    );
    if folds > 1 {
        line.push_str(&format!(
            " over {folds} folds, {} worse than before",
            match first.folds_worse_than_before {
                0 => "none".to_string(),
                n => n.to_string(),
            }
        ));
    }
    line.push(')');
    if !written.is_empty() {
        line.push_str(&format!("; wrote {}", written.join(", ")));
    }
    match warned {
        0 => {}
        1 => line.push_str("; 1 warning above"),
        n => line.push_str(&format!("; {n} warnings above")),
    }
    line
}

/// One line per fold (what `-v` adds): its points, the model chosen in it, and the first
/// method's RMSE against the nominal robot's on its held-out points (training points
/// without a test set).
pub fn fold_lines(cal: &Calibration) -> Vec<String> {
    let total = cal.folds.len();
    cal.folds
        .iter()
        .enumerate()
        .map(|(k, fold)| {
            let rmse = |m: &crate::calib::pipeline::SplitMetrics| m.test.unwrap_or(m.train).rmse;
            let after = fold
                .runs
                .first()
                .map_or(String::from("-"), |r| format!("{:.4}", rmse(&r.after)));
            format!(
                "calibrate: fold {}/{total}: {} training, {} held out; {}{}: RMSE {:.4} -> {after} mm",
                k + 1,
                fold.train.len(),
                fold.test.len(),
                fold.candidate.describe(cal.layout.model()),
                if fold.nominal { " (held at nominal)" } else { "" },
                rmse(&fold.before),
            )
        })
        .collect()
}

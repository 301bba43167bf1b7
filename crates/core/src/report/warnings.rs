//! Plain-language warnings about a calibration that a person should read before trusting
//! the calibrated parameters.

use crate::calib::pipeline::{Calibration, MethodRun};
use crate::calib::plausible::{Implausible, PLAUSIBLE_DEG, PLAUSIBLE_MM};

/// Data condition number above which the poses are called poorly excited.
const POOR_EXCITATION: f64 = 1e4;

/// Warnings for the first fold of `cal`.
pub fn warnings(cal: &Calibration) -> Vec<String> {
    let fold = &cal.folds[0];
    let mut out: Vec<String> = nominal_warning(cal).into_iter().collect();
    if fold.data.condition_number > POOR_EXCITATION {
        out.push(format!(
            "the training poses excite the free parameters poorly (condition number {:.1e}): \
             the fit interpolates between the recorded poses but may not extrapolate; \
             record poses that spread every joint, or tighten --prior",
            fold.data.condition_number
        ));
    }
    out.extend(fold.runs.iter().filter_map(implausible_warning));
    out
}

/// When no model is clearly better than the nominal robot: what the result is then.
fn nominal_warning(cal: &Calibration) -> Option<String> {
    let fold = &cal.folds[0];
    let selection = fold.selection.as_ref()?;
    if !selection.verdict.is_nominal() {
        return None;
    }
    Some(if fold.nominal {
        "no candidate model is clearly better than the nominal robot on the held-out \
         folds: the result is the nominal robot with its setup fitted (see the selection)"
            .to_string()
    } else {
        format!(
            "the given model ({}) is not clearly better than the nominal robot on the \
             held-out folds; it is used as asked by --model and --prior",
            fold.candidate.describe(cal.layout.model())
        )
    })
}

/// When `run` moved DH parameters beyond the plausible range: which, and why.
fn implausible_warning(run: &MethodRun) -> Option<String> {
    let far = &run.beyond_range;
    if far.is_empty() {
        return None;
    }
    let list: Vec<String> = far.iter().map(Implausible::describe).collect();
    let held: Vec<&str> = far
        .iter()
        .filter_map(|i| i.stands_in_for.as_deref())
        .collect();
    Some(if held.len() == far.len() {
        format!(
            "{}: DH parameters moved beyond {PLAUSIBLE_MM} mm / {PLAUSIBLE_DEG} deg from nominal ({}), \
             standing in for the held {} (one cable length cannot tell them apart); \
             give the cable attachment point in the robot file ([cable] tool_mm) to keep them nominal",
            run.method.name(),
            list.join(", "),
            held.join(", ")
        )
    } else {
        format!(
            "{}: DH parameters moved beyond {PLAUSIBLE_MM} mm / {PLAUSIBLE_DEG} deg from nominal ({}); \
             they absorb effects the model lacks rather than describe the arm",
            run.method.name(),
            list.join(", ")
        )
    })
}

//! Plain-language warnings about a calibration that a person should read before trusting
//! the calibrated parameters.

use crate::calib::params::Group;
use crate::calib::pipeline::Calibration;

/// Data condition number above which the poses are called poorly excited.
const POOR_EXCITATION: f64 = 1e4;
/// DH changes beyond these are larger than manufacturing tolerances of an arm.
const PLAUSIBLE_MM: f64 = 10.0;
const PLAUSIBLE_DEG: f64 = 2.0;

/// Warnings for the first fold of `cal`.
pub fn warnings(cal: &Calibration) -> Vec<String> {
    let mut out = Vec::new();
    let fold = &cal.folds[0];
    if fold.data.condition_number > POOR_EXCITATION {
        out.push(format!(
            "the training poses excite the free parameters poorly (condition number {:.1e}): \
             the fit interpolates between the recorded poses but may not extrapolate; \
             record poses that spread every joint, or tighten --prior",
            fold.data.condition_number
        ));
    }
    let layout = &cal.layout;
    for run in &fold.runs {
        let far: Vec<String> = run
            .free
            .iter()
            .filter(|&&j| layout.params[j].group == Group::Dh)
            .filter_map(|&j| {
                let d = layout.display_value(j, &run.x) - layout.display_value(j, &cal.nominal);
                let limit = if layout.params[j].is_angle {
                    PLAUSIBLE_DEG
                } else {
                    PLAUSIBLE_MM
                };
                (d.abs() > limit)
                    .then(|| format!("{} {d:+.2} {}", layout.params[j].name, layout.unit(j)))
            })
            .collect();
        if !far.is_empty() {
            out.push(format!(
                "{}: DH parameters moved beyond {PLAUSIBLE_MM} mm / {PLAUSIBLE_DEG} deg from nominal ({}); \
                 they absorb effects the model lacks rather than describe the arm",
                run.method.name(),
                far.join(", ")
            ));
        }
    }
    out
}

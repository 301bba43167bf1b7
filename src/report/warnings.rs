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
    // A held tool or anchor coordinate that a single free DH parameter stands in for.
    let stands_in = |dh: &str| -> Option<String> {
        cal.structural
            .pinned
            .iter()
            .find(|p| {
                (p.parameter.starts_with("tool_") || p.parameter.starts_with("p0_"))
                    && p.equivalent_to.len() == 1
                    && p.equivalent_to[0].0 == dh
            })
            .map(|p| p.parameter.clone())
    };
    for run in &fold.runs {
        let far: Vec<(String, Option<String>)> = run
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
                let name = &layout.params[j].name;
                (d.abs() > limit).then(|| {
                    (
                        format!("{name} {d:+.2} {}", layout.unit(j)),
                        stands_in(name),
                    )
                })
            })
            .collect();
        if far.is_empty() {
            continue;
        }
        let list: Vec<&str> = far.iter().map(|(t, _)| t.as_str()).collect();
        let held: Vec<&str> = far.iter().filter_map(|(_, h)| h.as_deref()).collect();
        if held.len() == far.len() {
            out.push(format!(
                "{}: DH parameters moved beyond {PLAUSIBLE_MM} mm / {PLAUSIBLE_DEG} deg from nominal ({}), \
                 standing in for the held {} (one cable length cannot tell them apart); \
                 give the cable attachment point in the robot file ([cable] tool_mm) to keep them nominal",
                run.method.name(),
                list.join(", "),
                held.join(", ")
            ));
        } else {
            out.push(format!(
                "{}: DH parameters moved beyond {PLAUSIBLE_MM} mm / {PLAUSIBLE_DEG} deg from nominal ({}); \
                 they absorb effects the model lacks rather than describe the arm",
                run.method.name(),
                list.join(", ")
            ));
        }
    }
    out
}

//! Plausibility of a calibrated robot: DH values that moved further from nominal than any
//! manufacturing error of an arm describe effects the model lacks, not the arm.

use super::identify::PinnedParameter;
use super::params::{Group, Layout};

/// DH length changes beyond this are larger than manufacturing tolerances of an arm, mm.
pub const PLAUSIBLE_MM: f64 = 10.0;
/// DH angle changes beyond this likewise, degrees.
pub const PLAUSIBLE_DEG: f64 = 2.0;

/// A DH parameter that moved beyond the plausible range.
#[derive(Debug, Clone, PartialEq)]
pub struct Implausible {
    pub parameter: String,
    /// Deviation from nominal in display units.
    pub deviation: f64,
    pub unit: &'static str,
    /// The held tool or anchor coordinate this DH value stands in for, if it is one (such
    /// a move is no fault of the fit: one cable length cannot tell the two apart).
    pub stands_in_for: Option<String>,
}

impl Implausible {
    /// "a3 +44.80 mm".
    pub fn describe(&self) -> String {
        format!("{} {:+.2} {}", self.parameter, self.deviation, self.unit)
    }
}

/// The free DH parameters of `x` beyond the plausible range of `nominal`, with what each
/// stands in for according to the structural analysis's `pinned` list.
pub fn beyond_range(
    layout: &Layout,
    nominal: &[f64],
    x: &[f64],
    free: &[usize],
    pinned: &[PinnedParameter],
) -> Vec<Implausible> {
    free.iter()
        .filter(|&&j| layout.params()[j].group == Group::Dh)
        .filter_map(|&j| {
            let d = layout.display_value(j, x) - layout.display_value(j, nominal);
            let limit = if layout.params()[j].is_angle {
                PLAUSIBLE_DEG
            } else {
                PLAUSIBLE_MM
            };
            let name = &layout.params()[j].name;
            (d.abs() > limit).then(|| Implausible {
                parameter: name.clone(),
                deviation: d,
                unit: layout.unit(j),
                stands_in_for: stands_in(pinned, name),
            })
        })
        .collect()
}

/// Only the moves that are not a stand-in for a held tool or anchor coordinate.
pub fn implausible(
    layout: &Layout,
    nominal: &[f64],
    x: &[f64],
    free: &[usize],
    pinned: &[PinnedParameter],
) -> Vec<Implausible> {
    let mut all = beyond_range(layout, nominal, x, free, pinned);
    all.retain(|i| i.stands_in_for.is_none());
    all
}

/// A held tool or anchor coordinate that the single free DH parameter `dh` stands in for.
fn stands_in(pinned: &[PinnedParameter], dh: &str) -> Option<String> {
    pinned
        .iter()
        .find(|p| {
            (p.parameter.starts_with("tool_") || p.parameter.starts_with("p0_"))
                && p.equivalent_to.len() == 1
                && p.equivalent_to[0].0 == dh
        })
        .map(|p| p.parameter.clone())
}

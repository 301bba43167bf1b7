//! The `calibrate compensate --json` document: every target's correction and a summary.
//! Its JSON Schema is derived from these types (`compensation_schema`) and shipped as
//! `docs/schema/compensation.schema.json`. `format_version` follows the rule of the
//! calibration report (`report::document`).

use super::Compensated;
use super::targets::{Target, is_met};
use cablecal_export::rapid::RapidName;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The version of the document these types write.
pub const FORMAT_VERSION: &str = "1.0";

/// The whole `calibrate compensate --json` document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CompensationReport {
    /// `MAJOR.MINOR` of this contract.
    pub format_version: String,
    /// The robots and the point the correction is for.
    pub setting: Setting,
    pub summary: CompensationSummary,
    /// Every target, in the order read.
    pub targets: Vec<CorrectedTarget>,
}

/// What the correction was computed for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Setting {
    /// The calibrated robot's name.
    pub calibrated: String,
    /// The nominal robot's name (the model the controller uses).
    pub nominal: String,
    /// Where the nominal robot came from: `--nominal`, `recorded` (the controller's table
    /// in the calibrated file) or `built-in`.
    pub nominal_source: String,
    /// The point the targets mean, in flange coordinates, mm.
    pub tool_mm: [f64; 3],
    /// `--tool`, or `cable point` (the calibrated file's measured point).
    pub tool_source: String,
    /// Whether the flange orientation was matched too (`--keep-orientation`).
    pub keep_orientation: bool,
}

/// Figures over all targets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CompensationSummary {
    pub targets: usize,
    /// Targets the correction could not meet.
    pub unmet: usize,
    /// Targets whose correction puts a joint outside its limits.
    pub outside_limits: usize,
    /// Median and largest distance the correction moves the point, mm.
    pub correction_median_mm: f64,
    pub correction_max_mm: f64,
    /// Largest miss left at the corrected joints, mm (`null` if a correction failed).
    pub residual_max_mm: Option<f64>,
    /// Largest change of the flange orientation against the nominal, degrees.
    pub orientation_max_deg: f64,
}

/// One target and its correction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CorrectedTarget {
    /// The name as read.
    pub name: String,
    /// The RAPID identifier it is written under.
    pub rapid_name: String,
    /// The original joints, degrees.
    pub joints_deg: Vec<f64>,
    /// The corrected joints, degrees.
    pub corrected_deg: Vec<f64>,
    /// How far the calibrated robot would miss the intended point at the original joints.
    pub correction_mm: f64,
    /// How far it misses at the corrected joints (`null` when the correction failed).
    pub residual_mm: Option<f64>,
    pub orientation_residual_deg: f64,
    /// Joints (1-based) the corrected target puts outside their limits.
    pub outside_limits: Vec<usize>,
    pub met: bool,
}

/// The document of a compensation.
pub fn compensation_report(
    setting: Setting,
    targets: &[Target],
    results: &[Compensated],
    names: &[RapidName],
) -> CompensationReport {
    let rows: Vec<CorrectedTarget> = targets
        .iter()
        .zip(results)
        .zip(names)
        .map(|((t, r), id)| CorrectedTarget {
            name: t.name.clone(),
            rapid_name: id.as_str().to_string(),
            joints_deg: t.joints_deg.clone(),
            corrected_deg: r.q.iter().map(|v| v.to_degrees()).collect(),
            correction_mm: r.correction_mm,
            residual_mm: r.residual_mm.is_finite().then_some(r.residual_mm),
            orientation_residual_deg: r.orientation_residual_deg,
            outside_limits: r.outside_limits.iter().map(|j| j + 1).collect(),
            met: is_met(r),
        })
        .collect();
    CompensationReport {
        format_version: FORMAT_VERSION.to_string(),
        setting,
        summary: summary(results),
        targets: rows,
    }
}

fn summary(results: &[Compensated]) -> CompensationSummary {
    let mut corrections: Vec<f64> = results.iter().map(|r| r.correction_mm).collect();
    corrections.sort_by(f64::total_cmp);
    let residual_max = results
        .iter()
        .map(|r| r.residual_mm)
        .try_fold(0.0_f64, |m, v| v.is_finite().then(|| m.max(v)));
    CompensationSummary {
        targets: results.len(),
        unmet: results.iter().filter(|r| !is_met(r)).count(),
        outside_limits: results
            .iter()
            .filter(|r| !r.outside_limits.is_empty())
            .count(),
        correction_median_mm: median_of_sorted(&corrections),
        correction_max_mm: corrections.last().copied().unwrap_or(0.0),
        residual_max_mm: residual_max,
        orientation_max_deg: results
            .iter()
            .map(|r| r.orientation_residual_deg)
            .fold(0.0, f64::max),
    }
}

/// The middle value of sorted `v` (the upper one of an even count, as the terminal
/// summary has always said), 0 for none.
fn median_of_sorted(v: &[f64]) -> f64 {
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// The JSON Schema (draft 2020-12) of the document.
pub fn compensation_schema() -> serde_json::Value {
    crate::schema::schema_of::<CompensationReport>("calibrate compensate --json")
}

//! The types of the `calibrate --json` document: the command-line contract other tools
//! parse. Its JSON Schema is derived from these types (`report_schema`) and shipped as
//! `docs/schema/calibrate-report.schema.json`; a test keeps the two equal.
//!
//! `format_version` is `MAJOR.MINOR`: the minor part grows when keys are added, the major
//! part when a key is renamed, removed or changes its meaning or unit. A reader should
//! refuse a major version it does not know. Lengths are in mm, angles in degrees unless a
//! key says otherwise; a figure that could not be computed (a condition number of a
//! singular matrix) is `null`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The version of the document these types write.
pub const FORMAT_VERSION: &str = "1.1";

/// The whole `calibrate --json` document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// `MAJOR.MINOR` of this contract (see the module documentation).
    pub format_version: String,
    /// The input file, or the list of them when there were several.
    pub input: Input,
    /// Points used (after screening), over every input.
    pub points: usize,
    /// The model of the first fold, e.g. `dh` or `dh+compliance`.
    pub model: String,
    /// What the inputs measure: a `--measurement` name (`cable`, `point`, `pose`, `ballbar`).
    pub measurement: String,
    /// `kinematic`, or `xyz-anchored` when positions were fitted to the inputs' x, y, z.
    pub position_model: String,
    /// The check of the inputs' recorded x, y, z against the nominal model, if they had any.
    pub xyz_check: Option<XyzCheckDoc>,
    pub split: SplitDoc,
    pub identifiability: Identifiability,
    pub selection: SelectionDoc,
    /// One entry per method, in the order they ran.
    pub results: Vec<MethodResult>,
    /// Plain-language warnings a person should read before trusting the result.
    pub warnings: Vec<String>,
}

/// One input path or several.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum Input {
    One(String),
    Many(Vec<String>),
}

/// Residual statistics over a set of points (mm, or degrees for orientation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MetricsDoc {
    pub rmse: f64,
    /// The paper's standard deviation (of the absolute residuals).
    pub std_paper: f64,
    pub std: f64,
    pub max: f64,
}

/// Metrics on the training points and on the held-out ones (`null` without a test set).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrainTest {
    pub train: MetricsDoc,
    pub test: Option<MetricsDoc>,
}

/// A tracker's metrics: training, held out (first fold) and pooled over the folds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ThreeWay {
    pub train: Option<MetricsDoc>,
    pub test: Option<MetricsDoc>,
    pub pooled: Option<MetricsDoc>,
}

/// Before (nominal robot) and after (calibrated) of one figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BeforeAfter<T> {
    pub before: T,
    pub after: T,
}

/// How points were split into training and test sets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SplitDoc {
    /// `random`, `blocks`, `groups:N`, `none`, ...
    pub kind: String,
    pub folds: usize,
    /// Each fold's seed (`null` for splits that take none).
    pub seeds: Vec<Option<u64>>,
}

/// The check of the inputs' x, y, z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct XyzCheckDoc {
    pub points: usize,
    pub verdict: String,
    pub rms_mm: f64,
    pub expected_mm: f64,
    pub rounding_mm: f64,
    pub joint_step_deg: Vec<f64>,
    pub xyz_step_mm: f64,
}

/// The structural analysis and the first fold's data conditioning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Identifiability {
    /// Every candidate parameter of the model.
    pub candidates: Vec<String>,
    pub structural_rank: usize,
    pub structural_condition_number: Option<f64>,
    /// The parameters fitted in the first fold.
    pub free: Vec<String>,
    pub data_condition_number: Option<f64>,
    pub unidentifiable: Vec<Unidentifiable>,
    pub pinned: Vec<Pinned>,
}

/// A combination of parameters the measurements cannot see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Unidentifiable {
    pub relative_singular_value: f64,
    /// Parameter name → coefficient in the combination.
    pub terms: BTreeMap<String, f64>,
}

/// A parameter held at nominal because others stand for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Pinned {
    pub parameter: String,
    pub equivalent_to: BTreeMap<String, f64>,
    pub residual: f64,
}

/// A model and its prior.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CandidateDoc {
    pub model: String,
    pub prior: Option<PriorDoc>,
}

/// The prior's standard deviations around nominal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PriorDoc {
    pub sigma_mm: f64,
    pub sigma_deg: f64,
}

/// A candidate as the selection scored it on its inner folds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScoredCandidate {
    pub model: String,
    pub prior: Option<PriorDoc>,
    /// Pooled RMSE over the inner held-out folds.
    pub rmse: f64,
    pub standard_error: f64,
    /// How many inner fits moved a parameter implausibly far.
    pub implausible: usize,
    pub fold_rmse: Vec<f64>,
    /// Relative spread of each model part's correction across the inner folds.
    pub part_spread: BTreeMap<String, Option<f64>>,
    pub stable: bool,
}

/// How the model was chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SelectionDoc {
    pub criterion: String,
    /// What the inner folds held out (absent when the model was given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub folds: Option<SelectionFolds>,
    /// The nominal robot on the same inner folds (absent when the model was given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<NominalScore>,
    pub candidates: Vec<ScoredCandidate>,
    pub chosen: CandidateDoc,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// The inner folds of the selection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SelectionFolds {
    pub kind: String,
    pub held_out_points: Vec<usize>,
}

/// The nominal robot's score on the inner folds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NominalScore {
    pub rmse: f64,
    pub fold_rmse: Vec<f64>,
}

/// One method, summarised over the folds, with the first fold's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MethodResult {
    /// The method's command-line name (`lm`, `ekf-qibas`, ...).
    pub method: String,
    pub label: String,
    /// Mean wall time per fold, s.
    pub seconds: f64,
    pub iterations: u64,
    pub iterations_to_converge: u64,
    /// The nominal robot (first fold's training points; test averaged over folds).
    pub before: TrainTest,
    pub after: TrainTest,
    /// A tracker's position metrics (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<BeforeAfter<ThreeWay>>,
    /// A pose calibration's orientation metrics (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<BeforeAfter<ThreeWay>>,
    /// Spread of the test RMSE over the folds.
    pub test_rmse_spread: f64,
    pub pooled: Pooled,
    /// Parameters that moved implausibly far from nominal.
    pub implausible: Vec<ImplausibleDoc>,
    pub prediction: Option<PredictionDoc>,
    /// The method on a separate recording (`--validate`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<ValidationDoc>,
    pub parameters: Parameters,
    /// The method in every fold (with several folds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeats: Option<Vec<Repeat>>,
    /// The true position error, for a simulated cell or `--synthetic` only (since 1.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthDoc>,
}

/// The true position error of the cable point over random poses within the joint limits,
/// where the truth is known (a simulated log, `--synthetic`); the fit never sees it. The
/// calibrated arm is placed by the turn about the base axis and the lift along it that fit
/// it best to the truth, which one cable cannot see (the first fold's fit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TruthDoc {
    /// Random poses the figures are taken over.
    pub poses: usize,
    pub position_rmse_mm: f64,
    pub position_max_mm: f64,
    /// The nominal robot with the cable point it was given.
    pub nominal_position_rmse_mm: f64,
    pub nominal_position_max_mm: f64,
}

/// Held-out metrics pooled over every fold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Pooled {
    pub before: Option<MetricsDoc>,
    pub after: Option<MetricsDoc>,
    pub folds: usize,
    pub folds_worse_than_before: usize,
}

/// A parameter beyond the plausible range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ImplausibleDoc {
    pub parameter: String,
    pub deviation: f64,
    pub unit: String,
}

/// What the parameter uncertainty predicts at new poses, and what held-out regions or
/// recordings measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PredictionDoc {
    /// RMS over random poses of the 3-D standard deviation of the measured point.
    pub position_sigma_mm: Option<f64>,
    /// The same per axis (the 3-D figure over √3).
    pub position_sigma_per_axis_mm: Option<f64>,
    /// The predicted standard deviation of the held-out cable lengths.
    pub test_length_sigma_mm: Option<f64>,
    /// The fit's residual standard deviation.
    pub residual_sigma_mm: Option<f64>,
    pub degrees_of_freedom: Option<f64>,
    /// What the selection's held-out regions or recordings measured.
    pub unseen_position_rmse_mm: Option<f64>,
    /// What those held-out folds were.
    pub unseen_folds: Option<String>,
}

/// A method on the separate recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ValidationDoc {
    pub points: usize,
    pub before: MetricsDoc,
    pub after: MetricsDoc,
    /// The recording's anchor (refitted unless the inputs had it).
    pub anchor_mm: [f64; 3],
    /// The parameters refitted on the recording.
    pub refitted: Vec<String>,
    /// A pose calibration's orientation there (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<BeforeAfter<Option<MetricsDoc>>>,
}

/// One row of the DH table (Hayati's β in `beta_deg`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DhRow {
    pub joint: usize,
    pub alpha_deg: f64,
    pub a_mm: f64,
    pub d_mm: f64,
    pub theta_deg: f64,
    pub beta_deg: f64,
}

/// A base-to-tracker transform: a base point `p` is at `rotation · p + translation_mm`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Setup {
    /// Three rows.
    pub rotation: [[f64; 3]; 3],
    pub translation_mm: [f64; 3],
}

/// Size of a radial-basis correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RbfDoc {
    pub centres: usize,
    pub width_rad: f64,
}

/// Two free parameters correlated beyond |r| = 0.9.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Correlation {
    pub a: String,
    pub b: String,
    pub r: f64,
}

/// The calibrated parameters. A cable calibration has `p0_mm`, `tool_mm` and
/// `offsets_mm` (and `anchors_mm` with one anchor per recording); a tracker has
/// `target_mm`, `setups` and, for poses, `target_rotation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Parameters {
    pub dh: Vec<DhRow>,
    /// The cable anchor in the base frame (first recording's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p0_mm: Option<[f64; 3]>,
    /// The cable point in flange coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool_mm: Option<[f64; 3]>,
    /// Each session's cable zero offset, by session label.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offsets_mm: Option<BTreeMap<String, f64>>,
    /// Each recording's anchor, by session label.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anchors_mm: Option<BTreeMap<String, [f64; 3]>>,
    /// The tracker target in flange coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_mm: Option<[f64; 3]>,
    /// The target's rotation in the flange frame (three rows; pose trackers).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_rotation: Option<[[f64; 3]; 3]>,
    /// Each tracker setup, by session label.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setups: Option<BTreeMap<String, Setup>>,
    /// The fitted parameters.
    pub free: Vec<String>,
    /// `NAME_UNIT` → calibrated minus nominal, in that unit.
    pub deviation_from_nominal: BTreeMap<String, f64>,
    /// `NAME_UNIT` → standard deviation, in that unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<BTreeMap<String, f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correlations: Option<Vec<Correlation>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rbf: Option<RbfDoc>,
}

/// A method in one fold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Repeat {
    pub seed: Option<u64>,
    /// Implausible parameters, described.
    pub implausible: Vec<String>,
    pub model: CandidateDoc,
    pub verdict: Option<String>,
    pub unseen_position_rmse_mm: Option<f64>,
    pub seconds: f64,
    pub iterations: usize,
    pub iterations_to_converge: usize,
    pub before: TrainTest,
    pub after: TrainTest,
}

/// The JSON Schema (draft 2020-12) of the document.
pub fn report_schema() -> serde_json::Value {
    crate::schema::schema_of::<Report>("calibrate --json")
}

//! One calibration run, in named steps: validate the inputs, guess the anchor, analyse
//! identifiability, then for every fold fit "before" (nominal robot, anchor and offsets
//! only), select the model by inner grouped cross-validation, run every requested method
//! with re-selection of the free set at its estimate, and measure it on the held-out
//! points; last, evaluate on a separate recording if one is given.

use super::anchor::trilaterate;
use super::fitting::{ModelSpec, before_fit, held_out_residuals, held_out_rows, sessions_seen};
use super::identify::{self, Analysis};
use super::inner_split;
use super::method::{Method, MethodSettings, PriorSettings};
use super::metrics::Metrics;
use super::model_selection::{self, Candidate, Context, Selection, Terms};
use super::params::{
    AnchorPer, Group, Layout, Measurement, ModelKind, Placement, TrackerSigma, Zero,
};
use super::plausible::{self, Implausible};
use super::residual::MeasurementModel;
use super::run::run_method;
use super::selection::{data_identifiable, refined};
use super::solve::Fit;
use super::solve::rows::RowModel;
use super::split::{Fold, Split, SplitError, folds};
use super::uncertainty::{self, Prediction, Uncertainty};
use super::validation::{self, Validation};
use super::xyz_check::{self, XyzCheck, XyzVerdict};
use cablecal_model::kinematics::Link;
use cablecal_model::kinematics::{controller_links_of, flange_pose, links_of};
use cablecal_model::point::{Dataset, Point};
use cablecal_model::robot::RobotFile;
use nalgebra::Vector3;
use rayon::prelude::*;
use std::sync::Mutex;
use std::time::Instant;

/// How LM's prior toward the nominal robot is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PriorChoice {
    /// Chosen per fold by inner grouped cross-validation (the default).
    Auto,
    /// As given (`None`: plain least squares).
    Given(Option<PriorSettings>),
}

/// Where a cable calibration takes the positions of the attachment point from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PositionModel {
    /// xyz-anchored when every input has x, y, z that pass [`xyz_check::check`], else
    /// kinematic (the default).
    #[default]
    Auto,
    /// The forward kinematics of the recorded joints.
    Kinematic,
    /// The inputs' x, y, z plus the change of the flange position the calibration makes.
    Xyz,
}

/// Everything that selects how a calibration is run.
#[derive(Debug, Clone)]
pub struct Settings {
    pub model: ModelKind,
    /// The optional model terms; `None`: chosen with the prior (compliance on or off).
    pub terms: Option<Terms>,
    pub prior: PriorChoice,
    pub fixed: Vec<Group>,
    pub methods: Vec<Method>,
    pub split: Split,
    pub train_fraction: f64,
    pub seed: u64,
    pub repeats: usize,
    /// The position model; automatic by default.
    pub position: PositionModel,
    /// Identify a gain error of the cable sensor as well (off by default).
    pub cable_gain: bool,
    /// What the inputs measure.
    pub measurement: Measurement,
    /// How a tracker's rows are weighed against each other.
    pub sigma: TrackerSigma,
    pub method: MethodSettings,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            model: ModelKind::Dh,
            terms: None,
            prior: PriorChoice::Auto,
            fixed: Vec::new(),
            methods: vec![Method::Lm],
            split: Split::Random,
            train_fraction: 0.8,
            seed: 42,
            repeats: 1,
            position: PositionModel::Auto,
            cable_gain: false,
            measurement: Measurement::default(),
            sigma: TrackerSigma::default(),
            method: MethodSettings::default(),
        }
    }
}

/// How many times the free set is re-selected at a method's estimate.
const REFINEMENTS: usize = 2;

/// Errors that stop a calibration before any result exists.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    #[error("{points} training points cannot identify {params} parameters")]
    TooFewPoints { points: usize, params: usize },
    #[error("the robot has {robot} joints but the data has {data}")]
    JointCount { robot: usize, data: usize },
    #[error("the xyz-anchored position model needs x, y, z columns in every input")]
    MissingXyz,
    #[error("the cable anchor cannot be estimated: the poses do not span space")]
    NoAnchor,
    #[error("no points to calibrate")]
    NoPoints,
    #[error("a {0} calibration needs a measured target {1} in every point")]
    MissingTarget(&'static str, &'static str),
    #[error("a {0} calibration needs a measured length in every point")]
    MissingLength(&'static str),
    #[error("tracker setup {0} has too few points (or all on one line) to be placed")]
    NoSetup(String),
    #[error(transparent)]
    Split(#[from] SplitError),
    #[error("invalid setting: {0}")]
    Setting(String),
    #[error("nothing left to fit: every parameter group is fixed (--fix)")]
    NothingToFit,
}

/// Train and test metrics of one parameter vector (for a tracker, of the positions), and
/// of the orientations of a `pose` calibration (degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitMetrics {
    pub train: Metrics,
    pub test: Option<Metrics>,
    pub orientation: Option<(Metrics, Option<Metrics>)>,
}

impl SplitMetrics {
    /// The metrics of unweighted train and test rows of `m`.
    fn of(m: Measurement, train: &[f64], test: &[f64]) -> Self {
        SplitMetrics {
            train: Metrics::of_rows(m, train).unwrap_or_default(),
            test: Metrics::of_rows(m, test),
            orientation: Metrics::orientation_of_rows(m, train)
                .map(|t| (t, Metrics::orientation_of_rows(m, test))),
        }
    }
}

/// One method on one fold.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodRun {
    pub method: Method,
    pub seconds: f64,
    pub iterations: usize,
    pub iterations_to_converge: usize,
    pub after: SplitMetrics,
    pub x: Vec<f64>,
    pub history: Vec<f64>,
    pub test_residuals: Vec<f64>,
    pub train_residuals: Vec<f64>,
    /// The free parameters of the final fit (after re-selection at the estimate).
    pub free: Vec<usize>,
    /// The learned error model of the RBF method.
    pub correction: Option<super::solve::rbf::RbfNet>,
    /// The parameters' covariance at the estimate (kinematic methods).
    pub uncertainty: Option<Uncertainty>,
    /// What that covariance predicts at new poses.
    pub prediction: Option<Prediction>,
    /// Predicted cable-length sigma at the test points from the parameter uncertainty, mm.
    pub test_length_sigma_mm: Option<f64>,
    /// The result on the separate recording of `--validate`, if any.
    pub validation: Option<Validation>,
    /// Its free DH parameters that moved beyond the plausible range, each with the held
    /// parameter it may stand in for: judged once, against the calibration's pinned set,
    /// when the calibration is assembled.
    pub beyond_range: Vec<Implausible>,
}

impl MethodRun {
    /// Its parameters beyond the plausible range that stand in for no held parameter.
    pub fn implausible(&self) -> Vec<Implausible> {
        let alone = |i: &&Implausible| i.stands_in_for.is_none();
        self.beyond_range.iter().filter(alone).cloned().collect()
    }
}

/// One fold: its "before" fit and every method run on it.
#[derive(Debug, Clone, PartialEq)]
pub struct FoldResult {
    pub seed: Option<u64>,
    pub train: Vec<usize>,
    pub test: Vec<usize>,
    pub free: Vec<usize>,
    pub data: Analysis,
    pub before_x: Vec<f64>,
    pub before: SplitMetrics,
    pub before_train_residuals: Vec<f64>,
    pub before_test_residuals: Vec<f64>,
    /// The model selection of this fold (when anything was left to choose).
    pub selection: Option<Selection>,
    /// The model every method of this fold used.
    pub candidate: Candidate,
    /// Whether the selection found no candidate clearly better than the nominal robot, so
    /// that every method fitted the setup only (the nominal verdict).
    pub nominal: bool,
    pub runs: Vec<MethodRun>,
}

/// The whole calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    pub layout: Layout,
    pub nominal: Vec<f64>,
    /// The structural analysis of the first fold's model.
    pub structural: Analysis,
    pub free: Vec<usize>,
    pub folds: Vec<FoldResult>,
    pub points: usize,
    /// Whether positions came from the inputs' x, y, z plus a DH correction.
    pub anchor_xyz: bool,
    /// What the check of the inputs' x, y, z found (cable calibrations whose position
    /// model was automatic or xyz-anchored).
    pub xyz_check: Option<XyzCheck>,
    /// Points of the separate recording (`--validate`), if any.
    pub validation_points: usize,
    /// Session labels, indexed like the layout's offsets (the inputs', then the
    /// validation recording's new ones).
    pub sessions: Vec<String>,
}

/// Unweighted residuals of a fit at the points of `model` (fitted to the sessions
/// `seen`), with its learned error model when it has one.
fn residuals_with(
    model: &MeasurementModel<'_>,
    fit: &super::solve::Fit,
    seen: &[bool],
) -> Vec<f64> {
    match &fit.correction {
        None => held_out_residuals(model, &fit.x, seen),
        Some(net) => held_out_rows(model, &fit.x, seen, |x| {
            let mut r = vec![0.0; model.len()];
            model.residuals_with(x, &|q| net.correction(q), &mut r);
            r
        }),
    }
}

/// The fixed parts of a calibration that every fold shares.
struct Setup<'a> {
    settings: &'a Settings,
    layout: &'a Layout,
    /// The controller's links, which computed the inputs' x, y, z.
    controller: &'a [Link],
    /// Whether positions are xyz-anchored.
    anchor_xyz: bool,
    limits: Vec<(f64, f64)>,
    x_nom: Vec<f64>,
    /// The groups held whatever the terms.
    fixed: Vec<Group>,
    /// Structural analysis and free set of each term set, computed on first use.
    structural: Mutex<Vec<(Terms, Analysis, Vec<usize>)>>,
    progress: &'a dyn Progress,
}

impl Setup<'_> {
    fn spec(&self) -> ModelSpec<'_> {
        ModelSpec {
            layout: self.layout,
            controller: self.controller,
            anchor_xyz: self.anchor_xyz,
        }
    }

    /// Whether the model is chosen by the selection (the nominal verdict applies), not
    /// given whole by `--model` and `--prior`.
    fn automatic(&self) -> bool {
        self.settings.terms.is_none() || self.settings.prior == PriorChoice::Auto
    }

    fn fixed_for(&self, terms: Terms) -> Vec<Group> {
        let mut f = self.fixed.clone();
        f.extend(terms.fixed_groups(self.layout.harmonic_order()));
        f
    }

    fn structural(&self, terms: Terms) -> (Analysis, Vec<usize>) {
        let cached = |s: &Mutex<Vec<(Terms, Analysis, Vec<usize>)>>| {
            let list = s.lock().unwrap_or_else(|e| e.into_inner());
            list.iter()
                .find(|s| s.0 == terms)
                .map(|(_, a, f)| (a.clone(), f.clone()))
        };
        if let Some(found) = cached(&self.structural) {
            return found;
        }
        let (a, f) = identify::structural(
            self.layout,
            &self.x_nom,
            &self.limits,
            &self.fixed_for(terms),
            &[],
            self.settings.seed,
        );
        self.structural
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((terms, a.clone(), f.clone()));
        (a, f)
    }

    /// What "before" fits of the base model: the cable's anchor and offsets, or each
    /// tracker setup's transform and the target on the flange.
    fn setup_cols(&self) -> Vec<usize> {
        let (_, free) = self.structural(Terms::default());
        free.into_iter()
            .filter(|&j| self.layout.params()[j].spec.before)
            .collect()
    }
}

/// Checks the points against the robot and the settings.
fn validate(robot: &RobotFile, data: &Dataset, settings: &Settings) -> Result<(), CalibError> {
    if data.points.is_empty() {
        return Err(CalibError::NoPoints);
    }
    if let Some(p) = data.points.iter().find(|p| p.q.len() != robot.joints.len()) {
        return Err(CalibError::JointCount {
            robot: robot.joints.len(),
            data: p.q.len(),
        });
    }
    let forced = settings.position == PositionModel::Xyz;
    if forced && data.points.iter().any(|p| p.xyz.is_none()) {
        return Err(CalibError::MissingXyz);
    }
    let m = settings.measurement;
    if data.points.iter().any(|p| !m.accepts(&p.reading)) {
        return Err(match m.reads_position() {
            true => CalibError::MissingTarget(m.name(), "position"),
            false => CalibError::MissingLength(m.name()),
        });
    }
    let no_turn = |p: &Point| p.target().is_some_and(|t| t.rotation.is_none());
    if m.reads_turn() && data.points.iter().any(no_turn) {
        return Err(CalibError::MissingTarget(m.name(), "orientation"));
    }
    if !(settings.train_fraction > 0.0 && settings.train_fraction <= 1.0) {
        return Err(CalibError::Setting(format!(
            "train fraction {} must be in (0, 1]",
            settings.train_fraction
        )));
    }
    Ok(())
}

/// The nominal vector with every recording's anchor from the robot file, or guessed from
/// its points (xyz-anchored to the `controller`'s flange when given): the training points
/// of `train`, or for a recording only `all` has (a separate recording) its own points.
fn initial_vector(
    robot: &RobotFile,
    layout: &Layout,
    links: &[Link],
    (train, all): (&Dataset, &Dataset),
    anchored_to: Option<&[Link]>,
) -> Result<Vec<f64>, CalibError> {
    let m = layout.measurement();
    // A zero the readings hold is none of the robot file's; nor is an anchor per setup.
    let offsets = match m.zero() {
        Zero::Fitted => &robot.cable.offsets_mm[..],
        Zero::Known => &[],
    };
    let given = match m.anchors() {
        AnchorPer::Recording => robot.cable.anchor_mm,
        AnchorPer::Session => None,
    };
    let mut x = layout.vector_from(robot, Vector3::zeros(), offsets);
    for r in 0..layout.anchors() {
        let of = |d: &Dataset| -> Vec<Point> {
            let points = d.points.iter();
            points
                .filter(|p| layout.anchor_of(p.session) == r)
                .cloned()
                .collect()
        };
        let mut points = of(train);
        if points.is_empty() {
            points = of(all);
        }
        let anchor = match given {
            Some(a) => Vector3::from(a),
            None => guess_anchor(layout, links, &x, &points, anchored_to)?,
        };
        let a0 = layout.anchor_index_of(r);
        for k in 0..3 {
            x[a0 + k] = anchor[k];
        }
    }
    Ok(x)
}

/// The anchor that the nominal robot of `x` puts at the points' cable lengths.
fn guess_anchor(
    layout: &Layout,
    links: &[Link],
    x: &[f64],
    points: &[Point],
    anchored_to: Option<&[Link]>,
) -> Result<Vector3<f64>, CalibError> {
    let tool = layout.tool(x);
    let pos: Vec<Vector3<f64>> = points
        .iter()
        .map(|p| {
            let pose = flange_pose(links, &p.q);
            let mut v = pose.transform(&tool);
            if let (Some(controller), Some(xyz)) = (anchored_to, p.xyz) {
                v += Vector3::from(xyz) - flange_pose(controller, &p.q).origin;
            }
            v
        })
        .collect();
    let lengths: Vec<f64> = points
        .iter()
        .map(|p| p.length().unwrap_or(f64::NAN) - x[layout.offset_index(p.session)])
        .collect();
    trilaterate(&pos, &lengths).ok_or(CalibError::NoAnchor)
}

/// The nominal vector of a tracker calibration, with the layout's frames set from the
/// first guess: the setups and the target from `train`, the setup of a session only
/// `all` has (a separate recording) from its own points with that target.
fn initial_tracker_vector(
    robot: &RobotFile,
    layout: Layout,
    links: &[Link],
    train: &Dataset,
    all: &Dataset,
) -> Result<(Layout, Vec<f64>), CalibError> {
    use super::tracker_start::{guess, place_setups};
    let sessions = layout.sessions();
    let tool = Vector3::from(robot.cable.tool_mm);
    let g = guess(links, &train.points, sessions, tool)
        .ok_or_else(|| CalibError::NoSetup(train.sessions.join(", ")))?;
    let mut setups = g.setups.clone();
    let placed = place_setups(links, &all.points, &g.target, sessions);
    let has = |d: &Dataset, s: usize| d.points.iter().any(|p| p.session == s);
    for (s, setup) in setups.iter_mut().enumerate() {
        if has(train, s) || !has(all, s) {
            continue;
        }
        let label = all.sessions.get(s).cloned().unwrap_or_default();
        *setup = placed[s].ok_or(CalibError::NoSetup(label))?;
    }
    let layout = layout.with_frames(setups.iter().map(|s| s.0).collect(), g.turn);
    let mut x = layout.vector_from(robot, Vector3::zeros(), &[]);
    for k in 0..3 {
        x[layout.tool_index() + k] = g.target[k];
        for (s, (_, u)) in setups.iter().enumerate() {
            x[layout.setup_index(s, k)] = u[k];
        }
    }
    Ok((layout, x))
}

/// The harmonic order the layout must carry: the highest any candidate model of
/// `settings` has, and at least the robot file's own (so the harmonics of a calibrated
/// robot given as nominal are kept, held where the model does not fit them).
fn harmonic_order(robot: &RobotFile, settings: &Settings) -> usize {
    let models = match settings.terms {
        Some(t) => usize::from(t.harmonic),
        None if settings.measurement.offers_harmonics() => {
            usize::from(model_selection::TRACKER_MAX_HARMONIC)
        }
        None => 1,
    };
    let file = robot
        .joints
        .iter()
        .map(|j| j.harmonic_amplitudes_deg().count());
    file.fold(models.max(1), usize::max)
}

/// The layout of the calibration (with a tracker's frames from the first guess) and the
/// nominal vector it starts from.
fn layout_and_start(
    robot: &RobotFile,
    links: &[Link],
    train_all: &Dataset,
    all: &Dataset,
    settings: &Settings,
    anchored_to: Option<&[Link]>,
) -> Result<(Layout, Vec<f64>), CalibError> {
    // A cable's anchor is a fact of the recording (the sensor may be moved between two),
    // a fixed point placed per setup the session's; a tracker's placements are its
    // sessions' own.
    let m = settings.measurement;
    let recordings = match (m.placement(), m.anchors()) {
        (Placement::Setup, _) => Vec::new(),
        (Placement::Anchor, AnchorPer::Recording) => all.session_recordings(),
        (Placement::Anchor, AnchorPer::Session) => (0..all.sessions.len()).collect(),
    };
    let layout = Layout::for_recordings(
        settings.model,
        links,
        all.sessions.len(),
        settings.measurement,
        harmonic_order(robot, settings),
        &recordings,
    )
    .with_sigma(settings.sigma);
    if settings.measurement.placement() == Placement::Setup {
        return initial_tracker_vector(robot, layout, links, train_all, all);
    }
    let x_nom = initial_vector(robot, &layout, links, (train_all, all), anchored_to)?;
    Ok((layout, x_nom))
}

/// Runs the calibration of `data` against the nominal `robot`.
pub fn calibrate(
    robot: &RobotFile,
    data: &Dataset,
    settings: &Settings,
) -> Result<Calibration, CalibError> {
    calibrate_and_validate(robot, data, None, settings)
}

/// What a long calibration tells as it goes (a progress bar): how many steps there are
/// (one method in one fold each), then each finished step. Called from the folds' threads;
/// it sees the work, never changes it.
pub trait Progress: Sync {
    fn steps(&self, _total: usize) {}
    fn step_done(&self) {}
}

/// No progress to tell.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {}

/// As [`calibrate`]; the points of `validation` (a separate recording, sessions matched by
/// label) are then predicted by every method's fit of the first fold with the robot held
/// and only the setup refitted (see [`validation`]).
pub fn calibrate_and_validate(
    robot: &RobotFile,
    data: &Dataset,
    validation: Option<&Dataset>,
    settings: &Settings,
) -> Result<Calibration, CalibError> {
    calibrate_with_progress(robot, data, validation, settings, &Silent)
}

/// The points of `data` and then of `validation`, each checked: one dataset, so that the
/// layout has an offset for every session of either.
fn joined(
    robot: &RobotFile,
    data: &Dataset,
    validation: Option<&Dataset>,
    settings: &Settings,
) -> Result<Dataset, CalibError> {
    validate(robot, data, settings)?;
    let mut all = data.clone();
    if let Some(v) = validation {
        validate(robot, v, settings)?;
        all.extend(v.clone());
    }
    Ok(all)
}

/// Every joint's limits, radians.
fn joint_limits(robot: &RobotFile) -> Vec<(f64, f64)> {
    robot
        .joints
        .iter()
        .map(|j| (j.min_deg.to_radians(), j.max_deg.to_radians()))
        .collect()
}

/// The folds of the settings' split over the training points.
fn fold_list(
    settings: &Settings,
    links: &[Link],
    train_all: &Dataset,
) -> Result<Vec<Fold>, CalibError> {
    let groups = fold_labels(settings, links, train_all);
    Ok(folds(
        settings.split,
        &groups,
        settings.train_fraction,
        settings.seed,
        settings.repeats,
    )?)
}

/// As [`calibrate_and_validate`], telling `progress` each method of each fold as it ends.
pub fn calibrate_with_progress(
    robot: &RobotFile,
    data: &Dataset,
    validation: Option<&Dataset>,
    settings: &Settings,
    progress: &dyn Progress,
) -> Result<Calibration, CalibError> {
    let all = joined(robot, data, validation, settings)?;
    let train_all = all.subset(&(0..data.points.len()).collect::<Vec<_>>());
    let links = links_of(robot);
    let controller = controller_links_of(robot);
    let (anchor_xyz, xyz_check) = position_model(settings, &controller, &all);
    let anchored_to = anchor_xyz.then_some(controller.as_slice());
    let (layout, x_nom) = layout_and_start(robot, &links, &train_all, &all, settings, anchored_to)?;
    let mut fixed = settings.fixed.clone();
    if !settings.cable_gain {
        fixed.push(Group::Gain);
    }
    let setup = Setup {
        settings,
        layout: &layout,
        controller: &controller,
        anchor_xyz,
        limits: joint_limits(robot),
        x_nom,
        fixed,
        structural: Mutex::new(Vec::new()),
        progress,
    };
    if setup.structural(Terms::default()).1.is_empty() {
        return Err(CalibError::NothingToFit);
    }
    let fold_list = fold_list(settings, &links, &train_all)?;
    progress.steps(fold_list.len() * settings.methods.len());
    // Folds are independent (each with its own seeds): they run in parallel and are
    // collected in order, so the result does not depend on the number of threads.
    let mut results = fold_list
        .par_iter()
        .enumerate()
        .map(|(r, fold)| run_fold(&setup, &train_all, fold, r))
        .collect::<Result<Vec<_>, _>>()?;
    if validation.is_some() {
        let held = all.subset(&(data.points.len()..all.points.len()).collect::<Vec<_>>());
        validate_runs(&setup, &train_all, &held, &mut results[0]);
    }
    let (structural, free) = setup.structural(results[0].candidate.terms);
    judge_plausibility(&mut results, &layout, &setup.x_nom, &structural);
    Ok(Calibration {
        layout: layout.clone(),
        nominal: setup.x_nom.clone(),
        structural,
        free,
        folds: results,
        points: data.points.len(),
        anchor_xyz,
        xyz_check,
        validation_points: validation.map_or(0, |v| v.points.len()),
        sessions: all.sessions.to_vec(),
    })
}

/// Every run's parameters beyond the plausible range, judged against the first fold's
/// pinned set (what the report lists and warns of).
fn judge_plausibility(folds: &mut [FoldResult], layout: &Layout, x_nom: &[f64], s: &Analysis) {
    for run in folds.iter_mut().flat_map(|f| f.runs.iter_mut()) {
        run.beyond_range = plausible::beyond_range(layout, x_nom, &run.x, &run.free, &s.pinned);
    }
}

/// What the outer split holds out together: every point's session for `sessions`, its
/// workspace region for `regions:K`, else its pose group.
fn fold_labels(settings: &Settings, links: &[Link], data: &Dataset) -> Vec<usize> {
    match settings.split {
        Split::Sessions => data.points.iter().map(|p| p.session).collect(),
        Split::Regions(k) => inner_split::region_labels(links, data, k, settings.seed),
        _ => data.points.iter().map(|p| p.group).collect(),
    }
}

/// Whether a calibration of `all` (the inputs and the validation recording) is
/// xyz-anchored, and what the check of their x, y, z found. A tracker's targets are
/// measured positions: there is nothing to check.
fn position_model(
    settings: &Settings,
    controller: &[Link],
    all: &Dataset,
) -> (bool, Option<XyzCheck>) {
    // Only a fit to an anchor in the base frame takes the controller's own positions.
    let anchored = settings.measurement.placement() == Placement::Anchor;
    if !anchored || settings.position == PositionModel::Kinematic {
        return (false, None);
    }
    let check = xyz_check::check(controller, &all.points);
    let used = settings.position == PositionModel::Xyz || check.verdict == XyzVerdict::Used;
    (used, Some(check))
}

/// The candidates left to choose from by the settings (one when nothing is left).
fn candidates(setup: &Setup<'_>) -> Vec<Candidate> {
    let s = setup.settings;
    let terms: Vec<Terms> = match s.terms {
        Some(t) => vec![t],
        None if setup.layout.compliance().is_empty() => vec![Terms::default()],
        None => {
            let mut t = vec![
                Terms::default(),
                Terms {
                    compliance: true,
                    harmonic: 0,
                },
            ];
            // A tracker's three or six rows per pose can carry the harmonic joint errors
            // too (two per joint); a cable's one length per pose is left the smaller set.
            // Orders 2 to 4 follow in the second round ([`higher_harmonics`]).
            if setup.layout.measurement().offers_harmonics() {
                t.push(Terms {
                    compliance: true,
                    harmonic: 1,
                });
            }
            t
        }
    };
    let priors = match s.prior {
        PriorChoice::Given(p) => vec![p],
        PriorChoice::Auto => model_selection::prior_grid(),
    };
    model_selection::grid(&terms, &priors)
}

/// The model of one fold: chosen by inner cross-validation when there is a choice.
fn choose_model(
    setup: &Setup<'_>,
    train: &Dataset,
    setup_cols: &[usize],
) -> (Candidate, Option<Selection>) {
    let cands = candidates(setup);
    let mut free_of = Vec::new();
    add_free_sets(setup, &cands, &mut free_of);
    let (base, _) = setup.structural(Terms::default());
    let context = |free_of| Context {
        spec: setup.spec(),
        x_nom: &setup.x_nom,
        setup: setup_cols,
        free_of,
        pinned: &base.pinned,
        lm: setup.settings.method.lm,
        seed: setup.settings.seed,
    };
    let Some(sel) = model_selection::select(&context(&free_of), train, &cands) else {
        // Too few points to cross-validate: the simplest candidate of the middle prior.
        return (cands[cands.len() / 2], None);
    };
    if cands.len() == 1 {
        return (cands[0], Some(sel));
    }
    let more = higher_harmonics(setup, sel.chosen());
    let mut with_more = free_of.clone();
    add_free_sets(setup, &more, &mut with_more);
    let sel = model_selection::extend(&context(&with_more), train, sel, &more);
    let refine = |model: &MeasurementModel<'_>, x: &[f64], cols: &[usize], c: &Candidate| {
        refine_fit(setup, model, x, cols, c)
    };
    let sel = model_selection::confirm(&context(&with_more), train, sel, &refine);
    (sel.chosen(), Some(sel))
}

/// LM's fit `x` of `model` over `cols` under `cand`, refitted up to [`REFINEMENTS`]
/// times over the free set re-selected at the estimate, as [`fit_refined`] does for the
/// final fit.
fn refine_fit(
    setup: &Setup<'_>,
    model: &MeasurementModel<'_>,
    x: &[f64],
    cols: &[usize],
    cand: &Candidate,
) -> Vec<f64> {
    let fixed = setup.fixed_for(cand.terms);
    let (mut x, mut free) = (x.to_vec(), cols.to_vec());
    for _ in 0..REFINEMENTS {
        let Some(again) = reselected(setup, model, &x, &free, &fixed) else {
            break;
        };
        let lm = &setup.settings.method.lm;
        x = super::fitting::lm_fit(model, &setup.x_nom, &x, &again, cand.prior, lm).x;
        free = again;
    }
    x
}

/// The free set re-selected at the estimate `x` (structurally, then as far as `model`'s
/// points can carry it), when it adds to `free` and the points suffice.
fn reselected(
    setup: &Setup<'_>,
    model: &MeasurementModel<'_>,
    x: &[f64],
    free: &[usize],
    fixed: &[Group],
) -> Option<Vec<usize>> {
    let (_, again) = identify::structural(
        setup.layout,
        x,
        &setup.limits,
        fixed,
        free,
        setup.settings.seed,
    );
    let again = refined(model, x, free, &again);
    (again.len() > free.len() && model.len() >= again.len()).then_some(again)
}

/// Adds the structural free set of every term set of `cands` not in `free_of` yet (the
/// inner folds look them up).
fn add_free_sets(setup: &Setup<'_>, cands: &[Candidate], free_of: &mut Vec<(Terms, Vec<usize>)>) {
    for c in cands {
        if !free_of.iter().any(|f| f.0 == c.terms) {
            free_of.push((c.terms, setup.structural(c.terms).1));
        }
    }
}

/// The second round of a tracker's selection: the chosen candidate's terms and prior with
/// joint harmonics of orders 2 to [`model_selection::TRACKER_MAX_HARMONIC`] (none when the
/// terms are given, for a cable, or when the first round did not choose the first order). Scoring them at the chosen prior only keeps the
/// round to three candidates instead of three term sets times every prior.
fn higher_harmonics(setup: &Setup<'_>, chosen: Candidate) -> Vec<Candidate> {
    let offered = setup.settings.terms.is_none() && setup.layout.measurement().offers_harmonics();
    // A higher order is offered only on top of a first order that earned its place.
    if !offered || chosen.terms.harmonic == 0 {
        return Vec::new();
    }
    (2..=model_selection::TRACKER_MAX_HARMONIC)
        .map(|harmonic| Candidate {
            terms: Terms {
                harmonic,
                ..chosen.terms
            },
            prior: chosen.prior,
        })
        .collect()
}

/// One fold: "before", the model selection, every method.
fn run_fold(
    setup: &Setup<'_>,
    data: &Dataset,
    fold: &super::split::Fold,
    r: usize,
) -> Result<FoldResult, CalibError> {
    let settings = setup.settings;
    let train = data.subset(&fold.train);
    let test = data.subset(&fold.test);
    let spec = setup.spec();
    let train_model = spec.build(&train.points);
    let test_model = spec.build(&test.points);
    let seen = sessions_seen(&train.points, setup.layout.sessions());
    let setup_cols = setup.setup_cols();
    enough_points(setup, &train)?;
    let before_x = before_fit(&train_model, &setup.x_nom, &setup_cols, &settings.method.lm);
    let (candidate, selection) = choose_model(setup, &train, &setup_cols);
    let nominal = setup.automatic() && selection.as_ref().is_some_and(|s| s.verdict.is_nominal());
    // The nominal verdict: the nominal robot with its setup, nothing of the arm moved.
    let free = match nominal {
        true => setup_cols.clone(),
        false => setup.structural(candidate.terms).1,
    };
    // What these training points can carry of the structurally free set.
    let fold_free = data_identifiable(&train_model, &before_x, &free);
    let data_analysis = data_conditioning(setup, &train_model, &before_x, &fold_free);
    let all_seen = vec![true; setup.layout.sessions()];
    let btr_r = held_out_residuals(&train_model, &before_x, &all_seen);
    let bte_r = held_out_residuals(&test_model, &before_x, &seen);
    let mut method_settings = settings.method;
    method_settings.prior = candidate.prior;
    let ctx = FoldModels {
        train: &train_model,
        test: &test_model,
        seen: &seen,
        candidate,
        nominal,
    };
    let seed = settings.seed.wrapping_add(r as u64);
    let runs = run_methods(setup, &ctx, (&before_x, &fold_free), &method_settings, seed);
    Ok(FoldResult {
        seed: fold.seed,
        train: fold.train.clone(),
        test: fold.test.clone(),
        free: fold_free,
        data: data_analysis,
        before_x,
        before: SplitMetrics::of(setup.layout.measurement(), &btr_r, &bte_r),
        before_train_residuals: btr_r,
        before_test_residuals: bte_r,
        selection,
        candidate,
        nominal,
        runs,
    })
}

/// Refuses a fold with fewer training points than the base model has free parameters.
fn enough_points(setup: &Setup<'_>, train: &Dataset) -> Result<(), CalibError> {
    let (_, base_free) = setup.structural(Terms::default());
    if train.points.len() < base_free.len() {
        return Err(CalibError::TooFewPoints {
            points: train.points.len(),
            params: base_free.len(),
        });
    }
    Ok(())
}

/// Every method of the settings on one fold, from `before_x` over `free`, telling the
/// progress each one's end.
fn run_methods(
    setup: &Setup<'_>,
    ctx: &FoldModels<'_>,
    (before_x, free): (&[f64], &[usize]),
    method_settings: &MethodSettings,
    seed: u64,
) -> Vec<MethodRun> {
    setup
        .settings
        .methods
        .iter()
        .map(|&m| {
            let run = run_one(setup, ctx, before_x, free, m, method_settings, seed);
            setup.progress.step_done();
            run
        })
        .collect()
}

/// The conditioning of `free` on the points of `model` at `x`.
fn data_conditioning(
    setup: &Setup<'_>,
    model: &MeasurementModel<'_>,
    x: &[f64],
    free: &[usize],
) -> Analysis {
    let names: Vec<String> = free
        .iter()
        .map(|&j| setup.layout.params()[j].name.clone())
        .collect();
    let jac = identify::normalised_jacobian(model, x, free);
    identify::analyse(&identify::reduced(jac), &names)
}

/// The models of one fold's training and test points.
struct FoldModels<'a> {
    train: &'a MeasurementModel<'a>,
    test: &'a MeasurementModel<'a>,
    seen: &'a [bool],
    candidate: Candidate,
    /// Whether the selection's verdict holds the arm at nominal.
    nominal: bool,
}

/// One method on one fold, with re-selection of the free set at its estimate.
fn run_one(
    setup: &Setup<'_>,
    fold: &FoldModels<'_>,
    before_x: &[f64],
    fold_free: &[usize],
    method: Method,
    ms: &MethodSettings,
    seed: u64,
) -> MethodRun {
    let start = Instant::now();
    let (fit, free) = fit_refined(setup, fold, before_x, fold_free, method, ms, seed);
    let seconds = start.elapsed().as_secs_f64();
    assess(setup, fold, method, fit, free, seconds, seed)
}

/// Runs `method` from `before_x` over `fold_free`, then, for the kinematic methods, up to
/// [`REFINEMENTS`] more times over the free set re-selected at the estimate: directions
/// that vanish at the nominal geometry (intersecting or parallel axes) can become
/// identifiable away from it. Returns the fit and its final free set.
fn fit_refined(
    setup: &Setup<'_>,
    fold: &FoldModels<'_>,
    before_x: &[f64],
    fold_free: &[usize],
    method: Method,
    ms: &MethodSettings,
    seed: u64,
) -> (Fit, Vec<usize>) {
    let train_model = fold.train;
    if fold.nominal && method.is_kinematic() {
        return (nominal_fit(train_model, before_x), fold_free.to_vec());
    }
    let mut fit = run_method(
        method,
        train_model,
        &setup.x_nom,
        before_x,
        fold_free,
        ms,
        seed,
    );
    let mut fit_free = fold_free.to_vec();
    let rounds = if method.is_kinematic() && !fold.nominal {
        REFINEMENTS
    } else {
        0
    };
    let fixed = setup.fixed_for(fold.candidate.terms);
    for _ in 0..rounds {
        let Some(again) = reselected(setup, train_model, &fit.x, &fit_free, &fixed) else {
            break;
        };
        let next = run_method(method, train_model, &setup.x_nom, &fit.x, &again, ms, seed);
        fit.history.extend_from_slice(&next.history[1..]);
        fit.iterations += next.iterations;
        fit.x = next.x;
        fit.prior = next.prior;
        fit_free = again;
    }
    (fit, fit_free)
}

/// The nominal verdict's result: exactly "before" (the nominal robot with its setup
/// fitted), so that a fold the verdict holds at nominal scores what nominal scores.
fn nominal_fit(train_model: &MeasurementModel<'_>, before_x: &[f64]) -> Fit {
    let rows = train_model.residual_vec(before_x);
    Fit {
        x: before_x.to_vec(),
        iterations: 0,
        history: vec![Metrics::of(&rows).map_or(0.0, |m| m.rmse)],
        correction: None,
        prior: None,
    }
}

/// The figures of one fitted method on its fold: residuals, metrics, covariance and the
/// predicted accuracy at new poses.
fn assess(
    setup: &Setup<'_>,
    fold: &FoldModels<'_>,
    method: Method,
    fit: Fit,
    free: Vec<usize>,
    seconds: f64,
    seed: u64,
) -> MethodRun {
    let train_model = fold.train;
    let tr_r = residuals_with(train_model, &fit, &vec![true; setup.layout.sessions()]);
    let te_r = residuals_with(fold.test, &fit, fold.seen);
    let uncertainty = method
        .is_kinematic()
        .then(|| uncertainty::covariance(train_model, &fit.x, &free, fit.prior.as_ref()))
        .flatten();
    let prediction = uncertainty
        .as_ref()
        .map(|u| uncertainty::predict(setup.layout, &fit.x, u, &setup.limits, seed));
    let test_length_sigma_mm = uncertainty
        .as_ref()
        .filter(|_| !fold.test.is_empty())
        .map(|u| uncertainty::length_sigma(fold.test, &fit.x, u));
    MethodRun {
        method,
        seconds,
        iterations: fit.iterations,
        iterations_to_converge: fit.iterations_to_converge(),
        after: SplitMetrics::of(setup.layout.measurement(), &tr_r, &te_r),
        x: fit.x,
        history: fit.history,
        test_residuals: te_r,
        train_residuals: tr_r,
        free,
        correction: fit.correction,
        uncertainty,
        prediction,
        test_length_sigma_mm,
        validation: None,
        beyond_range: Vec::new(),
    }
}

/// Evaluates every kinematic method of `fold` on the separate recording `held`.
fn validate_runs(setup: &Setup<'_>, train: &Dataset, held: &Dataset, fold: &mut FoldResult) {
    let spec = setup.spec();
    let model = spec.build(&held.points);
    let trained = sessions_seen(&train.subset(&fold.train).points, setup.layout.sessions());
    let cols = validation::setup_cols(&model, &trained);
    let lm = setup.settings.method.lm;
    let before = validation::evaluate(&model, &fold.before_x, &cols, &lm);
    for run in fold.runs.iter_mut().filter(|r| r.method.is_kinematic()) {
        let after = validation::evaluate(&model, &run.x, &cols, &lm);
        run.validation = Some(Validation {
            points: held.points.len(),
            before: before.clone(),
            after,
        });
    }
}

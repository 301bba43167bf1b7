//! One calibration run: anchor guess, identifiability, the "before" fit, then every
//! requested method on every fold, with metrics on train and test.

use super::anchor::trilaterate;
use super::identify::{self, Analysis};
use super::method::{Method, MethodSettings};
use super::metrics::Metrics;
use super::params::{Group, Layout, ModelKind, links_of};
use super::residual::CableModel;
use super::robot::RobotFile;
use super::run::run_method;
use super::selection::{data_identifiable, refined};
use super::solve::lm::levenberg_marquardt;
use super::solve::solver_scale;
use super::split::{Split, folds};
use crate::input::{Dataset, Point};
use nalgebra::Vector3;
use std::time::Instant;

/// Everything that selects how a calibration is run.
#[derive(Debug, Clone)]
pub struct Settings {
    pub model: ModelKind,
    pub fixed: Vec<Group>,
    pub methods: Vec<Method>,
    pub split: Split,
    pub train_fraction: f64,
    pub seed: u64,
    pub repeats: usize,
    /// The xyz-anchored variant (never the default).
    pub anchor_xyz: bool,
    /// Identify a gain error of the cable sensor as well (off by default).
    pub cable_gain: bool,
    pub method: MethodSettings,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            model: ModelKind::Dh,
            fixed: Vec::new(),
            methods: vec![Method::Lm],
            split: Split::Random,
            train_fraction: 0.8,
            seed: 42,
            repeats: 1,
            anchor_xyz: false,
            cable_gain: false,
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
    #[error("--anchor-xyz needs x, y, z columns in every input")]
    MissingXyz,
    #[error("the cable anchor cannot be estimated: the poses do not span space")]
    NoAnchor,
    #[error("invalid setting: {0}")]
    Setting(String),
}

/// Train and test metrics of one parameter vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitMetrics {
    pub train: Metrics,
    pub test: Option<Metrics>,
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
    pub runs: Vec<MethodRun>,
}

/// The whole calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    pub layout: Layout,
    pub nominal: Vec<f64>,
    pub structural: Analysis,
    pub free: Vec<usize>,
    pub folds: Vec<FoldResult>,
    pub points: usize,
    /// Whether positions came from the inputs' x, y, z plus a DH correction.
    pub anchor_xyz: bool,
}

fn metrics_of(model: &CableModel<'_>, x: &[f64]) -> (Option<Metrics>, Vec<f64>) {
    let r = model.residual_vec(x);
    (Metrics::of(&r), r)
}

/// Metrics of a fit, with its learned error model when it has one.
fn metrics_with(model: &CableModel<'_>, fit: &super::solve::Fit) -> (Option<Metrics>, Vec<f64>) {
    match &fit.correction {
        None => metrics_of(model, &fit.x),
        Some(net) => {
            let mut r = vec![0.0; model.len()];
            model.residuals_with(&fit.x, &|q| net.correction(q), &mut r);
            (Metrics::of(&r), r)
        }
    }
}

/// Builds the model of `points` for the chosen variant.
fn model_for<'a>(
    layout: &'a Layout,
    points: &'a [Point],
    nominal: &[super::kinematics::Link],
    anchor_xyz: bool,
) -> CableModel<'a> {
    if anchor_xyz {
        CableModel::anchored(layout, points, nominal)
    } else {
        CableModel::new(layout, points)
    }
}

/// Runs the calibration of `data` against the nominal `robot`.
pub fn calibrate(
    robot: &RobotFile,
    data: &Dataset,
    settings: &Settings,
) -> Result<Calibration, CalibError> {
    let links = links_of(robot);
    if let Some(p) = data.points.iter().find(|p| p.q.len() != links.len()) {
        return Err(CalibError::JointCount {
            robot: links.len(),
            data: p.q.len(),
        });
    }
    if settings.anchor_xyz && data.points.iter().any(|p| p.xyz.is_none()) {
        return Err(CalibError::MissingXyz);
    }
    if !(settings.train_fraction > 0.0 && settings.train_fraction <= 1.0) {
        return Err(CalibError::Setting(format!(
            "train fraction {} must be in (0, 1]",
            settings.train_fraction
        )));
    }
    let layout = Layout::new(settings.model, &links, data.sessions.len());
    let limits: Vec<(f64, f64)> = robot
        .joints
        .iter()
        .map(|j| (j.min_deg.to_radians(), j.max_deg.to_radians()))
        .collect();

    // First guess of the anchor from all points (it only seeds the fits).
    let mut x_nom = layout.vector_from(robot, Vector3::zeros(), &robot.cable.offsets_mm);
    let anchor = match robot.cable.anchor_mm {
        Some(a) => Vector3::from(a),
        None => {
            let tool = layout.tool(&x_nom);
            let pos: Vec<Vector3<f64>> = data
                .points
                .iter()
                .map(|p| {
                    let pose = super::kinematics::flange_pose(&links, &p.q);
                    let mut v = pose.transform(&tool);
                    if let (true, Some(xyz)) = (settings.anchor_xyz, p.xyz) {
                        v += Vector3::from(xyz) - pose.origin;
                    }
                    v
                })
                .collect();
            let lengths: Vec<f64> = data
                .points
                .iter()
                .map(|p| p.length - x_nom[layout.offset_index(p.session)])
                .collect();
            trilaterate(&pos, &lengths).ok_or(CalibError::NoAnchor)?
        }
    };
    let a0 = layout.anchor_index();
    for k in 0..3 {
        x_nom[a0 + k] = anchor[k];
    }

    let mut fixed = settings.fixed.clone();
    if !settings.cable_gain {
        fixed.push(Group::Gain);
    }
    let (structural, free) =
        identify::structural(&layout, &x_nom, &limits, &fixed, &[], settings.seed);
    let fold_list = folds(
        settings.split,
        data.points.len(),
        settings.train_fraction,
        settings.seed,
        settings.repeats,
    );
    let anchor_and_offsets: Vec<usize> = free
        .iter()
        .copied()
        .filter(|&j| matches!(layout.params[j].group, Group::P0 | Group::Offsets))
        .collect();
    let mut results = Vec::with_capacity(fold_list.len());
    for (r, fold) in fold_list.iter().enumerate() {
        let train = data.subset(&fold.train);
        let test = data.subset(&fold.test);
        let train_model = model_for(&layout, &train.points, &links, settings.anchor_xyz);
        let test_model = model_for(&layout, &test.points, &links, settings.anchor_xyz);

        if train.points.len() < free.len() {
            return Err(CalibError::TooFewPoints {
                points: train.points.len(),
                params: free.len(),
            });
        }
        // "Before": the nominal robot with only the anchor and the offsets fitted.
        let before_cols = data_identifiable(&train_model, &x_nom, &anchor_and_offsets);
        let scale = solver_scale(&layout, &before_cols);
        let before_fit = levenberg_marquardt(
            &train_model,
            &x_nom,
            &before_cols,
            &scale,
            &settings.method.lm,
            None,
        );
        let before_x = before_fit.x;

        // What these training points can carry of the structurally free set.
        let fold_free = data_identifiable(&train_model, &before_x, &free);
        let names: Vec<String> = fold_free
            .iter()
            .map(|&j| layout.params[j].name.clone())
            .collect();
        let data_analysis = identify::analyse(
            &identify::normalised_jacobian(&train_model, &before_x, &fold_free),
            &names,
        );
        let (btr, btr_r) = metrics_of(&train_model, &before_x);
        let (bte, bte_r) = metrics_of(&test_model, &before_x);
        let before = SplitMetrics {
            train: btr.unwrap_or_default(),
            test: bte,
        };
        let mut runs = Vec::with_capacity(settings.methods.len());
        for &method in &settings.methods {
            let start = Instant::now();
            let method_seed = settings.seed.wrapping_add(r as u64);
            let mut fit = run_method(
                method,
                &train_model,
                &x_nom,
                &before_x,
                &fold_free,
                &settings.method,
                method_seed,
            );
            // Directions that vanish at the nominal geometry (intersecting or parallel axes)
            // can become identifiable away from it: re-select at the estimate and continue.
            let mut fit_free = fold_free.clone();
            let rounds = if method.is_kinematic() {
                REFINEMENTS
            } else {
                0
            };
            for _ in 0..rounds {
                let (_, again) = identify::structural(
                    &layout,
                    &fit.x,
                    &limits,
                    &fixed,
                    &fit_free,
                    settings.seed,
                );
                let again = refined(&train_model, &fit.x, &fit_free, &again);
                if again.len() <= fit_free.len() || train.points.len() < again.len() {
                    break;
                }
                let next = run_method(
                    method,
                    &train_model,
                    &x_nom,
                    &fit.x,
                    &again,
                    &settings.method,
                    method_seed,
                );
                fit.history.extend_from_slice(&next.history[1..]);
                fit.iterations += next.iterations;
                fit.x = next.x;
                fit_free = again;
            }
            let seconds = start.elapsed().as_secs_f64();
            let (tr, tr_r) = metrics_with(&train_model, &fit);
            let (te, te_r) = metrics_with(&test_model, &fit);
            runs.push(MethodRun {
                method,
                seconds,
                iterations: fit.iterations,
                iterations_to_converge: fit.iterations_to_converge(),
                after: SplitMetrics {
                    train: tr.unwrap_or_default(),
                    test: te,
                },
                x: fit.x,
                history: fit.history,
                test_residuals: te_r,
                train_residuals: tr_r,
                free: fit_free,
                correction: fit.correction.clone(),
            });
        }
        results.push(FoldResult {
            seed: fold.seed,
            train: fold.train.clone(),
            test: fold.test.clone(),
            free: fold_free,
            data: data_analysis,
            before_x,
            before,
            before_train_residuals: btr_r,
            before_test_residuals: bte_r,
            runs,
        });
    }
    Ok(Calibration {
        layout,
        nominal: x_nom,
        structural,
        free,
        folds: results,
        points: data.points.len(),
        anchor_xyz: settings.anchor_xyz,
    })
}

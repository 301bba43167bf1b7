//! The `calibrate --json` document (`document::Report`) built from a calibration: the
//! figures are the pipeline's; this module only picks and names them.

use super::deviation::deviations;
use super::document::{
    BeforeAfter, CandidateDoc, Correlation, DhRow, FORMAT_VERSION, Identifiability, ImplausibleDoc,
    Input, MethodResult, MetricsDoc, NominalScore, Parameters, Pinned, Pooled, PredictionDoc,
    PriorDoc, RbfDoc, Repeat, Report, ScoredCandidate, SelectionDoc, SelectionFolds, Setup,
    SplitDoc, ThreeWay, TrainTest, TruthDoc, Unidentifiable, ValidationDoc, XyzCheckDoc,
};
use super::summary::{MethodSummary, Summary, summarise};
use crate::calib::metrics::Metrics;
use crate::calib::model_selection::{Candidate, Selection};
use crate::calib::params::{Layout, ModelKind, Placement, ReadingKind};
use crate::calib::pipeline::{Calibration, MethodRun, SplitMetrics};
use crate::calib::plausible::Implausible;
use crate::calib::truth::Truth;
use crate::calib::uncertainty::Uncertainty;
use crate::calib::validation::Validation;
use crate::calib::xyz_check::XyzCheck;
use cablecal_model::robot::RobotFile;
use std::collections::BTreeMap;

fn metrics(m: Metrics) -> MetricsDoc {
    MetricsDoc {
        rmse: m.rmse,
        std_paper: m.std_paper,
        std: m.std,
        max: m.max,
    }
}

fn train_test(train: Metrics, test: Option<Metrics>) -> TrainTest {
    TrainTest {
        train: metrics(train),
        test: test.map(metrics),
    }
}

fn split(m: &SplitMetrics) -> TrainTest {
    train_test(m.train, m.test)
}

fn xyz(v: nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Calibrated parameters of a full vector: the DH table, the cell, and the deviation of
/// every free parameter from its nominal value.
fn parameters(
    layout: &Layout,
    nominal: &[f64],
    x: &[f64],
    free: &[usize],
    sessions: &[String],
) -> Parameters {
    let dh = dh_rows(layout, x);
    let deviation_from_nominal = deviations(layout, nominal, x, free)
        .iter()
        .map(|d| (d.key(), d.value))
        .collect();
    let mut out = Parameters {
        dh,
        p0_mm: None,
        tool_mm: None,
        offsets_mm: None,
        anchors_mm: None,
        target_mm: None,
        target_rotation: None,
        setups: None,
        free: free
            .iter()
            .map(|&j| layout.params()[j].name.clone())
            .collect(),
        deviation_from_nominal,
        sigma: None,
        correlations: None,
        rbf: None,
    };
    if layout.measurement().placement() == Placement::Setup {
        out.target_mm = Some(xyz(layout.tool(x)));
        out.target_rotation = layout
            .measurement()
            .reads_turn()
            .then(|| rows_of(&layout.target_rotation(x)));
        out.setups = Some(tracker_setups(layout, x, sessions));
        return out;
    }
    cable_cell(&mut out, layout, x, sessions);
    out
}

/// The DH table of `x`, a row per joint.
fn dh_rows(layout: &Layout, x: &[f64]) -> Vec<DhRow> {
    (0..layout.links())
        .map(|i| {
            let v = |k| x[layout.link_param(i, k)];
            DhRow {
                joint: i + 1,
                alpha_deg: v(0).to_degrees(),
                a_mm: v(1),
                d_mm: v(2),
                theta_deg: v(3).to_degrees(),
                beta_deg: v(4).to_degrees(),
            }
        })
        .collect()
}

/// The cable's cell in `out`: anchor, tool point, offsets, and the anchor of each
/// session's recording when there are several.
fn cable_cell(out: &mut Parameters, layout: &Layout, x: &[f64], sessions: &[String]) {
    out.p0_mm = Some(xyz(layout.anchor(x)));
    out.tool_mm = Some(xyz(layout.tool(x)));
    out.offsets_mm = Some(
        sessions
            .iter()
            .enumerate()
            .map(|(s, label)| (label.clone(), x[layout.offset_index(s)]))
            .collect(),
    );
    if layout.anchors() > 1 {
        // One anchor per recording: each session's, keyed by its label (p0_mm is the
        // first recording's).
        out.anchors_mm = Some(
            sessions
                .iter()
                .enumerate()
                .map(|(s, label)| (label.clone(), xyz(layout.anchor_at(x, layout.anchor_of(s)))))
                .collect(),
        );
    }
}

/// Every tracker setup's base-to-tracker transform: a base point `p` is at `R p + t` in
/// that tracker's frame.
fn tracker_setups(layout: &Layout, x: &[f64], sessions: &[String]) -> BTreeMap<String, Setup> {
    sessions
        .iter()
        .enumerate()
        .map(|(s, label)| {
            let (r, t) = layout.setup_transform(x, s);
            let setup = Setup {
                rotation: rows_of(&r),
                translation_mm: xyz(t),
            };
            (label.clone(), setup)
        })
        .collect()
}

/// A rotation as three rows.
fn rows_of(r: &nalgebra::Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]])
}

/// What the check of the inputs' x, y, z found (see `calib::xyz_check`).
fn xyz_check(c: &XyzCheck) -> XyzCheckDoc {
    XyzCheckDoc {
        points: c.points,
        verdict: c.verdict.name().to_string(),
        rms_mm: c.rms_mm,
        expected_mm: c.expected_mm,
        rounding_mm: c.rounding_mm,
        joint_step_deg: c.joint_step_deg.clone(),
        xyz_step_mm: c.xyz_step_mm,
    }
}

/// The whole document for `calibrate --json`.
pub fn report(cal: &Calibration, input: &[String], split_name: &str) -> Report {
    let summary = summarise(cal);
    let first = &cal.folds[0];
    Report {
        format_version: FORMAT_VERSION.to_string(),
        input: match input {
            [one] => Input::One(one.clone()),
            many => Input::Many(many.to_vec()),
        },
        points: cal.points,
        model: first.candidate.terms.name(cal.layout.model()),
        measurement: cal.layout.measurement().name().to_string(),
        position_model: if cal.anchor_xyz {
            "xyz-anchored"
        } else {
            "kinematic"
        }
        .to_string(),
        xyz_check: cal.xyz_check.as_ref().map(xyz_check),
        split: SplitDoc {
            kind: split_name.to_string(),
            folds: cal.folds.len(),
            seeds: cal.folds.iter().map(|f| f.seed).collect(),
        },
        identifiability: identifiability(cal),
        selection: selection(
            first.selection.as_ref(),
            &first.candidate,
            cal.layout.model(),
        ),
        results: (0..summary.methods.len())
            .map(|k| method_result(cal, &summary, k))
            .collect(),
        warnings: super::warnings(cal),
    }
}

/// `doc` with each kinematic cable result's true position error against `truth` (see
/// [`TruthDoc`]); `robot` is the nominal robot file the calibration started from.
pub fn with_truth(mut doc: Report, cal: &Calibration, robot: &RobotFile, truth: &Truth) -> Report {
    for (k, result) in doc.results.iter_mut().enumerate() {
        result.truth = truth_of(cal, k, robot, truth);
    }
    doc
}

/// The true position error of method `k`'s first fit, if it is a kinematic cable model.
pub fn truth_of(cal: &Calibration, k: usize, robot: &RobotFile, truth: &Truth) -> Option<TruthDoc> {
    let run = &cal.folds[0].runs.get(k)?;
    // The truth is aligned on the placement a cable cannot see (its anchor's frame).
    if cal.layout.measurement().placement() != Placement::Anchor || !run.method.is_kinematic() {
        return None;
    }
    let calibrated = cal.layout.robot_file(&run.x, robot, "calibrated");
    let after = truth.calibrated_error(&calibrated, robot);
    let before = truth.nominal_error(robot);
    Some(TruthDoc {
        poses: crate::calib::truth::POSES,
        position_rmse_mm: after.rmse_mm,
        position_max_mm: after.max_mm,
        nominal_position_rmse_mm: before.rmse_mm,
        nominal_position_max_mm: before.max_mm,
    })
}

/// A tracker's position metrics (mm; the same figures as `before`, `after` and `pooled`).
fn tracker_position(summary: &Summary, m: &MethodSummary) -> BeforeAfter<ThreeWay> {
    let three = |s: &MethodSummary| ThreeWay {
        train: Some(metrics(s.train)),
        test: s.test.map(metrics),
        pooled: s.pooled_test.map(metrics),
    };
    BeforeAfter {
        before: three(&summary.before),
        after: three(m),
    }
}

/// A pose calibration's orientation metrics (degrees), before and after method `k`.
fn tracker_orientation(cal: &Calibration, summary: &Summary, k: usize) -> BeforeAfter<ThreeWay> {
    let train = |s: &SplitMetrics| s.orientation.map(|o| metrics(o.0));
    let first = &cal.folds[0];
    let m = &summary.methods[k];
    BeforeAfter {
        before: ThreeWay {
            train: train(&first.before),
            test: summary.before.orientation_test.map(metrics),
            pooled: summary.before.orientation_pooled.map(metrics),
        },
        after: ThreeWay {
            train: train(&first.runs[k].after),
            test: m.orientation_test.map(metrics),
            pooled: m.orientation_pooled.map(metrics),
        },
    }
}

fn implausible_docs(far: &[Implausible]) -> Vec<ImplausibleDoc> {
    far.iter()
        .map(|i| ImplausibleDoc {
            parameter: i.parameter.clone(),
            deviation: i.deviation,
            unit: i.unit.to_string(),
        })
        .collect()
}

/// One entry of `results`: method `k` summarised over the folds, with the first fold's
/// parameters, uncertainty and validation.
fn method_result(cal: &Calibration, summary: &Summary, k: usize) -> MethodResult {
    let m = &summary.methods[k];
    let first = &cal.folds[0];
    let run0 = &first.runs[k];
    let folds = cal.folds.len();
    let far = run0.implausible();
    let reading = cal.layout.measurement().reading();
    let position = reading != ReadingKind::Length;
    let pose = reading == ReadingKind::PositionAndTurn;
    let unseen = first
        .selection
        .as_ref()
        .map(|s| (s, s.unseen_rmse(first.nominal)));
    MethodResult {
        method: run0.method.name().to_string(),
        label: run0.method.label().to_string(),
        seconds: m.seconds,
        iterations: m.iterations.round() as u64,
        iterations_to_converge: m.iterations_to_converge.round() as u64,
        before: train_test(summary.before.train, summary.before.test),
        after: train_test(m.train, m.test),
        position: position.then(|| tracker_position(summary, m)),
        orientation: pose.then(|| tracker_orientation(cal, summary, k)),
        test_rmse_spread: m.rmse_spread,
        pooled: Pooled {
            before: summary.before.pooled_test.map(metrics),
            after: m.pooled_test.map(metrics),
            folds,
            folds_worse_than_before: m.folds_worse_than_before,
        },
        implausible: implausible_docs(&far),
        prediction: prediction(run0, unseen),
        validation: run0.validation.as_ref().map(|v| validation(cal, v)),
        parameters: run_parameters(cal, run0),
        repeats: (folds > 1).then(|| repeats(cal, k)),
        truth: None,
    }
}

/// `validation`: a method on the separate recording, and what was refitted there.
fn validation(cal: &Calibration, v: &Validation) -> ValidationDoc {
    ValidationDoc {
        points: v.points,
        before: metrics(v.before.metrics),
        after: metrics(v.after.metrics),
        anchor_mm: v.after.anchor_mm,
        refitted: v.after.refitted.clone(),
        orientation: cal.layout.measurement().reads_turn().then(|| BeforeAfter {
            before: v.before.orientation.map(metrics),
            after: v.after.orientation.map(metrics),
        }),
    }
}

/// `parameters` of one run: the calibrated values, their sigmas and correlations, and the
/// size of an RBF correction.
fn run_parameters(cal: &Calibration, run: &MethodRun) -> Parameters {
    let mut params = parameters(&cal.layout, &cal.nominal, &run.x, &run.free, &cal.sessions);
    if let Some(u) = &run.uncertainty {
        params.sigma = Some(sigma(&cal.layout, u));
        params.correlations = Some(correlations(&cal.layout, u));
    }
    params.rbf = run.correction.as_ref().map(|net| RbfDoc {
        centres: net.centres.len(),
        width_rad: net.width,
    });
    params
}

/// `repeats`: method `k` in every fold.
fn repeats(cal: &Calibration, k: usize) -> Vec<Repeat> {
    cal.folds
        .iter()
        .map(|f| {
            let r = &f.runs[k];
            let far = r.implausible();
            Repeat {
                seed: f.seed,
                implausible: far.iter().map(Implausible::describe).collect(),
                model: candidate(&f.candidate, cal.layout.model()),
                verdict: f.selection.as_ref().map(|s| s.verdict.name().to_string()),
                unseen_position_rmse_mm: f.selection.as_ref().map(|s| s.unseen_rmse(f.nominal)),
                seconds: r.seconds,
                iterations: r.iterations,
                iterations_to_converge: r.iterations_to_converge,
                before: split(&f.before),
                after: split(&r.after),
            }
        })
        .collect()
}

/// `identifiability`: the structural analysis and the first fold's data conditioning.
fn identifiability(cal: &Calibration) -> Identifiability {
    let structural = &cal.structural;
    let first = &cal.folds[0];
    let named = |pairs: &[(String, f64)]| pairs.iter().cloned().collect::<BTreeMap<_, _>>();
    Identifiability {
        candidates: structural.parameters.clone(),
        structural_rank: structural.rank,
        structural_condition_number: finite(structural.condition_number),
        free: first
            .free
            .iter()
            .map(|&j| cal.layout.params()[j].name.clone())
            .collect(),
        data_condition_number: finite(first.data.condition_number),
        unidentifiable: structural
            .unidentifiable
            .iter()
            .map(|c| Unidentifiable {
                relative_singular_value: c.relative_singular_value,
                terms: named(&c.terms),
            })
            .collect(),
        pinned: structural
            .pinned
            .iter()
            .map(|p| Pinned {
                parameter: p.parameter.clone(),
                equivalent_to: named(&p.equivalent_to),
                residual: p.residual,
            })
            .collect(),
    }
}

/// `parameters.sigma`: the standard deviation of every free parameter, keyed and scaled
/// like `deviation_from_nominal`.
fn sigma(layout: &Layout, u: &Uncertainty) -> BTreeMap<String, f64> {
    u.free
        .iter()
        .zip(&u.sigma)
        .map(|(&j, &s)| {
            let key = format!("{}_{}", layout.params()[j].name, layout.unit(j));
            (key, s * layout.display_scale(j))
        })
        .collect()
}

/// Pairs of free parameters correlated beyond |r| = 0.9.
fn correlations(layout: &Layout, u: &Uncertainty) -> Vec<Correlation> {
    let name = |i: usize| layout.params()[u.free[i]].name.clone();
    u.correlations
        .iter()
        .map(|&(a, b, r)| Correlation {
            a: name(a),
            b: name(b),
            r,
        })
        .collect()
}

/// `"prediction"`: what the parameter uncertainty predicts at new poses, and what the
/// selection's held-out folds measured on unseen regions (or recordings); `None` when
/// there is neither.
fn prediction(run: &MethodRun, unseen: Option<(&Selection, f64)>) -> Option<PredictionDoc> {
    let covariance = run.prediction.zip(run.uncertainty.as_ref());
    if covariance.is_none() && unseen.is_none() {
        return None;
    }
    Some(PredictionDoc {
        position_sigma_mm: covariance.map(|(p, _)| p.position_sigma_mm),
        position_sigma_per_axis_mm: covariance.map(|(p, _)| p.position_sigma_axis_mm),
        test_length_sigma_mm: covariance.and(run.test_length_sigma_mm),
        residual_sigma_mm: covariance.map(|(_, u)| u.noise_mm),
        degrees_of_freedom: covariance.map(|(_, u)| u.dof),
        unseen_position_rmse_mm: unseen.map(|(_, rmse)| rmse),
        unseen_folds: unseen.map(|(sel, _)| sel.kind.name().to_string()),
    })
}

fn candidate(c: &Candidate, base: ModelKind) -> CandidateDoc {
    CandidateDoc {
        model: c.terms.name(base),
        prior: c.prior.map(|p| PriorDoc {
            sigma_mm: p.sigma_mm,
            sigma_deg: p.sigma_deg,
        }),
    }
}

/// `"selection"`: how the model was chosen (criterion, every candidate's inner score,
/// the chosen one); the model as given when nothing was left to choose.
fn selection(sel: Option<&Selection>, chosen: &Candidate, base: ModelKind) -> SelectionDoc {
    let Some(sel) = sel else {
        return SelectionDoc {
            criterion: "none (the model was given)".to_string(),
            folds: None,
            nominal: None,
            candidates: Vec::new(),
            chosen: candidate(chosen, base),
            verdict: None,
            reason: None,
        };
    };
    let candidates = sel
        .scored
        .iter()
        .map(|s| {
            let c = candidate(&s.candidate, base);
            ScoredCandidate {
                model: c.model,
                prior: c.prior,
                rmse: s.rmse(),
                standard_error: s.standard_error(),
                implausible: s.implausible,
                fold_rmse: s.folds.fold_rmse(),
                part_spread: s
                    .part_spread
                    .iter()
                    .map(|(name, spread)| (name.clone(), finite(*spread)))
                    .collect(),
                stable: s.is_stable(),
            }
        })
        .collect();
    SelectionDoc {
        criterion: sel.criterion.clone(),
        folds: Some(SelectionFolds {
            kind: sel.kind.name().to_string(),
            held_out_points: sel.fold_sizes(),
        }),
        nominal: Some(NominalScore {
            rmse: sel.nominal.pooled_rmse(),
            fold_rmse: sel.nominal.fold_rmse(),
        }),
        candidates,
        chosen: candidate(chosen, base),
        verdict: Some(sel.verdict.name().to_string()),
        reason: Some(sel.verdict.reason().to_string()),
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

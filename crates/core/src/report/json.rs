//! The JSON object of the command-line contract:
//! `{"input", "points", "results": [{"method", "seconds", "iterations", "before": {"train",
//! "test"}, "after": {...}, "parameters": {...}}]}`, metrics in mm, plus identifiability and
//! (with several folds) a `"repeats"` list per result.

use super::summary::summarise;
use crate::calib::metrics::Metrics;
use crate::calib::model_selection::{Candidate, Selection};
use crate::calib::params::{Layout, Measurement, ModelKind};
use crate::calib::pipeline::{Calibration, MethodRun, SplitMetrics};
use crate::calib::plausible::{Implausible, implausible};
use crate::calib::uncertainty::Uncertainty;
use crate::calib::validation::Validation;
use crate::calib::xyz_check::XyzCheck;
use serde_json::{Map, Value, json};

fn metrics(m: Option<Metrics>) -> Value {
    match m {
        Some(m) => json!({"rmse": m.rmse, "std_paper": m.std_paper, "std": m.std, "max": m.max}),
        None => Value::Null,
    }
}

fn split(m: &SplitMetrics) -> Value {
    json!({"train": metrics(Some(m.train)), "test": metrics(m.test)})
}

/// Calibrated parameters of a full vector: the DH table, the cell, and the deviation of
/// every free parameter from its nominal value.
pub(super) fn parameters(
    layout: &Layout,
    nominal: &[f64],
    x: &[f64],
    free: &[usize],
    sessions: &[String],
) -> Value {
    let dh: Vec<Value> = (0..layout.links)
        .map(|i| {
            let v = |k| x[layout.link_param(i, k)];
            json!({
                "joint": i + 1,
                "alpha_deg": v(0).to_degrees(),
                "a_mm": v(1),
                "d_mm": v(2),
                "theta_deg": v(3).to_degrees(),
                "beta_deg": v(4).to_degrees(),
            })
        })
        .collect();
    let a = layout.anchor(x);
    let t = layout.tool(x);
    let mut offsets = Map::new();
    for (s, label) in sessions.iter().enumerate() {
        offsets.insert(label.clone(), json!(x[layout.offset_index(s)]));
    }
    let mut deviation = Map::new();
    for &j in free {
        let d = layout.display_value(j, x) - layout.display_value(j, nominal);
        deviation.insert(
            format!("{}_{}", layout.params[j].name, layout.unit(j)),
            json!(d),
        );
    }
    let free: Vec<String> = free
        .iter()
        .map(|&j| layout.params[j].name.clone())
        .collect();
    if layout.measurement.is_tracker() {
        return json!({
            "dh": dh,
            "target_mm": [t.x, t.y, t.z],
            "target_rotation": (layout.measurement == Measurement::Pose)
                .then(|| rows_of(&layout.target_rotation(x))),
            "setups": tracker_setups(layout, x, sessions),
            "free": free,
            "deviation_from_nominal": deviation,
        });
    }
    let mut out = json!({
        "dh": dh,
        "p0_mm": [a.x, a.y, a.z],
        "tool_mm": [t.x, t.y, t.z],
        "offsets_mm": offsets,
        "free": free,
        "deviation_from_nominal": deviation,
    });
    if layout.anchors() > 1 {
        // One anchor per recording: each session's, keyed by its label (p0_mm is the
        // first recording's).
        let anchors: Map<String, Value> = sessions
            .iter()
            .enumerate()
            .map(|(s, label)| {
                let a = layout.anchor_at(x, layout.anchor_of(s));
                (label.clone(), json!([a.x, a.y, a.z]))
            })
            .collect();
        out["anchors_mm"] = Value::Object(anchors);
    }
    out
}

/// Every tracker setup's base-to-tracker transform: a base point `p` is at `R p + t` in
/// that tracker's frame.
fn tracker_setups(layout: &Layout, x: &[f64], sessions: &[String]) -> Value {
    let mut out = Map::new();
    for (s, label) in sessions.iter().enumerate() {
        let (r, t) = layout.setup_transform(x, s);
        out.insert(
            label.clone(),
            json!({"rotation": rows_of(&r), "translation_mm": [t.x, t.y, t.z]}),
        );
    }
    Value::Object(out)
}

/// A rotation as three rows.
fn rows_of(r: &nalgebra::Matrix3<f64>) -> Value {
    json!(
        (0..3)
            .map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]])
            .collect::<Vec<_>>()
    )
}

/// What the check of the inputs' x, y, z found (see `calib::xyz_check`).
fn xyz_check(c: &XyzCheck) -> Value {
    json!({
        "points": c.points,
        "verdict": c.verdict.name(),
        "rms_mm": c.rms_mm,
        "expected_mm": c.expected_mm,
        "rounding_mm": c.rounding_mm,
        "joint_step_deg": c.joint_step_deg,
        "xyz_step_mm": c.xyz_step_mm,
    })
}

/// The whole JSON document for `calibrate --json`.
pub fn to_json(cal: &Calibration, input: &[String], split_name: &str) -> Value {
    let summary = summarise(cal);
    let first = &cal.folds[0];
    let results: Vec<Value> = (0..summary.methods.len())
        .map(|k| method_result(cal, &summary, k))
        .collect();
    json!({
        "input": if input.len() == 1 { json!(input[0]) } else { json!(input) },
        "points": cal.points,
        "model": first.candidate.terms.name(cal.layout.model),
        "measurement": cal.layout.measurement.name(),
        "position_model": if cal.anchor_xyz { "xyz-anchored" } else { "kinematic" },
        "xyz_check": cal.xyz_check.as_ref().map(xyz_check),
        "split": {"kind": split_name, "folds": cal.folds.len(), "seeds": cal.folds.iter().map(|f| f.seed).collect::<Vec<_>>()},
        "identifiability": identifiability(cal),
        "selection": selection(first.selection.as_ref(), &first.candidate, cal.layout.model),
        "results": results,
        "warnings": super::warnings(cal),
    })
}

/// A tracker's position metrics (mm; the same figures as `before`, `after` and `pooled`).
fn tracker_position(summary: &super::Summary, m: &super::summary::MethodSummary) -> Value {
    json!({
        "before": {"train": metrics(Some(summary.before.train)), "test": metrics(summary.before.test), "pooled": metrics(summary.before.pooled_test)},
        "after": {"train": metrics(Some(m.train)), "test": metrics(m.test), "pooled": metrics(m.pooled_test)},
    })
}

/// A pose calibration's orientation metrics (degrees), before and after method `k`.
fn tracker_orientation(cal: &Calibration, summary: &super::Summary, k: usize) -> Value {
    let m = &summary.methods[k];
    let train = |s: &SplitMetrics| s.orientation.map(|o| o.0);
    let first = &cal.folds[0];
    json!({
        "before": {"train": metrics(train(&first.before)), "test": metrics(summary.before.orientation_test), "pooled": metrics(summary.before.orientation_pooled)},
        "after": {"train": metrics(train(&first.runs[k].after)), "test": metrics(m.orientation_test), "pooled": metrics(m.orientation_pooled)},
    })
}

/// One entry of `results`: method `k` summarised over the folds, with the first fold's
/// parameters, uncertainty and validation.
fn method_result(cal: &Calibration, summary: &super::Summary, k: usize) -> Value {
    let m = &summary.methods[k];
    let run0 = &cal.folds[0].runs[k];
    let folds = cal.folds.len();
    let far = implausible(
        &cal.layout,
        &cal.nominal,
        &run0.x,
        &run0.free,
        &cal.structural.pinned,
    );
    let mut obj = Map::new();
    obj.insert("method".into(), json!(run0.method.name()));
    obj.insert("label".into(), json!(run0.method.label()));
    obj.insert("seconds".into(), json!(m.seconds));
    obj.insert("iterations".into(), json!(m.iterations.round() as u64));
    obj.insert(
        "iterations_to_converge".into(),
        json!(m.iterations_to_converge.round() as u64),
    );
    obj.insert(
        "before".into(),
        json!({"train": metrics(Some(summary.before.train)), "test": metrics(summary.before.test)}),
    );
    obj.insert(
        "after".into(),
        json!({"train": metrics(Some(m.train)), "test": metrics(m.test)}),
    );
    if cal.layout.measurement.is_tracker() {
        obj.insert("position".into(), tracker_position(summary, m));
    }
    if cal.layout.measurement == Measurement::Pose {
        obj.insert("orientation".into(), tracker_orientation(cal, summary, k));
    }
    obj.insert("test_rmse_spread".into(), json!(m.rmse_spread));
    obj.insert(
        "pooled".into(),
        json!({
            "before": metrics(summary.before.pooled_test),
            "after": metrics(m.pooled_test),
            "folds": folds,
            "folds_worse_than_before": m.folds_worse_than_before,
        }),
    );
    obj.insert(
        "implausible".into(),
        json!(
            far.iter()
                .map(
                    |i| json!({"parameter": i.parameter, "deviation": i.deviation, "unit": i.unit})
                )
                .collect::<Vec<_>>()
        ),
    );
    let first = &cal.folds[0];
    let unseen = first
        .selection
        .as_ref()
        .map(|s| (s, s.unseen_rmse(first.nominal)));
    obj.insert("prediction".into(), prediction(run0, unseen));
    if let Some(v) = &run0.validation {
        obj.insert("validation".into(), validation(cal, v));
    }
    obj.insert("parameters".into(), run_parameters(cal, run0));
    if folds > 1 {
        obj.insert("repeats".into(), repeats(cal, k));
    }
    Value::Object(obj)
}

/// `validation`: a method on the separate recording, and what was refitted there.
fn validation(cal: &Calibration, v: &Validation) -> Value {
    let mut val = json!({
        "points": v.points,
        "before": metrics(Some(v.before.metrics)),
        "after": metrics(Some(v.after.metrics)),
        "anchor_mm": v.after.anchor_mm,
        "refitted": v.after.refitted,
    });
    if cal.layout.measurement == Measurement::Pose {
        val["orientation"] = json!({
            "before": metrics(v.before.orientation),
            "after": metrics(v.after.orientation),
        });
    }
    val
}

/// `parameters` of one run: the calibrated values, their sigmas and correlations, and the
/// size of an RBF correction.
fn run_parameters(cal: &Calibration, run: &MethodRun) -> Value {
    let mut params = parameters(&cal.layout, &cal.nominal, &run.x, &run.free, &cal.sessions);
    if let Some(u) = &run.uncertainty {
        params["sigma"] = sigma(&cal.layout, u);
        params["correlations"] = correlations(&cal.layout, u);
    }
    if let Some(net) = &run.correction {
        params["rbf"] = json!({"centres": net.centres.len(), "width_rad": net.width});
    }
    params
}

/// `repeats`: method `k` in every fold.
fn repeats(cal: &Calibration, k: usize) -> Value {
    cal.folds
        .iter()
        .map(|f| {
            let r = &f.runs[k];
            json!({
                "seed": f.seed,
                "implausible": implausible(&cal.layout, &cal.nominal, &r.x, &r.free, &cal.structural.pinned)
                    .iter().map(Implausible::describe).collect::<Vec<_>>(),
                "model": selection(f.selection.as_ref(), &f.candidate, cal.layout.model)["chosen"],
                "verdict": f.selection.as_ref().map(|s| s.verdict.name()),
                "unseen_position_rmse_mm": f.selection.as_ref().map(|s| s.unseen_rmse(f.nominal)),
                "seconds": r.seconds,
                "iterations": r.iterations,
                "iterations_to_converge": r.iterations_to_converge,
                "before": split(&f.before),
                "after": split(&r.after),
            })
        })
        .collect()
}

/// `identifiability`: the structural analysis and the first fold's data conditioning.
fn identifiability(cal: &Calibration) -> Value {
    let structural = &cal.structural;
    let first = &cal.folds[0];
    let unident: Vec<Value> = structural
        .unidentifiable
        .iter()
        .map(|c| {
            let terms: Map<String, Value> =
                c.terms.iter().map(|(n, v)| (n.clone(), json!(v))).collect();
            json!({"relative_singular_value": c.relative_singular_value, "terms": terms})
        })
        .collect();
    json!({
        "candidates": structural.parameters,
        "structural_rank": structural.rank,
        "structural_condition_number": finite(structural.condition_number),
        "free": first.free.iter().map(|&j| cal.layout.params[j].name.clone()).collect::<Vec<_>>(),
        "data_condition_number": finite(first.data.condition_number),
        "unidentifiable": unident,
        "pinned": structural.pinned.iter().map(|p| json!({
            "parameter": p.parameter,
            "equivalent_to": p.equivalent_to.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<Map<String, Value>>(),
            "residual": p.residual,
        })).collect::<Vec<_>>(),
    })
}

/// `parameters.sigma`: the standard deviation of every free parameter, keyed and scaled
/// like `deviation_from_nominal`.
fn sigma(layout: &Layout, u: &Uncertainty) -> Value {
    let mut out = Map::new();
    for (&j, &s) in u.free.iter().zip(&u.sigma) {
        out.insert(
            format!("{}_{}", layout.params[j].name, layout.unit(j)),
            json!(s * layout.display_scale(j)),
        );
    }
    Value::Object(out)
}

/// Pairs of free parameters correlated beyond |r| = 0.9.
fn correlations(layout: &Layout, u: &Uncertainty) -> Value {
    json!(u
        .correlations
        .iter()
        .map(|&(a, b, r)| json!({"a": layout.params[u.free[a]].name, "b": layout.params[u.free[b]].name, "r": r}))
        .collect::<Vec<_>>())
}

/// `"prediction"`: what the parameter uncertainty predicts at new poses, and what the
/// selection's held-out folds measured on unseen regions (or recordings).
fn prediction(run: &MethodRun, unseen: Option<(&Selection, f64)>) -> Value {
    let mut out = match (&run.prediction, &run.uncertainty) {
        (Some(p), Some(u)) => json!({
            "position_sigma_mm": p.position_sigma_mm,
            "position_sigma_per_axis_mm": p.position_sigma_axis_mm,
            "test_length_sigma_mm": run.test_length_sigma_mm,
            "residual_sigma_mm": u.noise_mm,
            "degrees_of_freedom": u.dof,
        }),
        _ => json!({}),
    };
    if let Some((sel, rmse)) = unseen {
        out["unseen_position_rmse_mm"] = json!(rmse);
        out["unseen_folds"] = json!(sel.kind.name());
    }
    if out.as_object().is_some_and(Map::is_empty) {
        return Value::Null;
    }
    out
}

fn candidate(c: &Candidate, base: ModelKind) -> Value {
    json!({
        "model": c.terms.name(base),
        "prior": c.prior.map(|p| json!({"sigma_mm": p.sigma_mm, "sigma_deg": p.sigma_deg})),
    })
}

/// `"selection"`: how the model was chosen (criterion, every candidate's inner score,
/// the chosen one), or null when nothing was left to choose.
pub(super) fn selection(sel: Option<&Selection>, chosen: &Candidate, base: ModelKind) -> Value {
    let Some(sel) = sel else {
        return json!({"criterion": "none (the model was given)", "candidates": [], "chosen": candidate(chosen, base)});
    };
    let candidates: Vec<Value> = sel
        .scored
        .iter()
        .map(|s| {
            let mut v = candidate(&s.candidate, base);
            v["rmse"] = json!(s.rmse());
            v["standard_error"] = json!(s.standard_error());
            v["implausible"] = json!(s.implausible);
            v["fold_rmse"] = json!(s.folds.fold_rmse());
            let parts: Map<String, Value> = s
                .part_spread
                .iter()
                .map(|(name, spread)| (name.clone(), finite(*spread)))
                .collect();
            v["part_spread"] = Value::Object(parts);
            v["stable"] = json!(s.is_stable());
            v
        })
        .collect();
    json!({
        "criterion": sel.criterion,
        "folds": {"kind": sel.kind.name(), "held_out_points": sel.fold_sizes()},
        "nominal": {"rmse": sel.nominal.pooled_rmse(), "fold_rmse": sel.nominal.fold_rmse()},
        "candidates": candidates,
        "chosen": candidate(chosen, base),
        "verdict": sel.verdict.name(),
        "reason": sel.verdict.reason(),
    })
}

fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

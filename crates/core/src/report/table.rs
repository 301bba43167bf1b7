//! Terminal tables in the shape of the paper's Tables II (accuracy), III (convergence) and
//! IV (calibrated DH), plus a short identifiability report.

use super::document::TruthDoc;
use super::summary::Summary;
use crate::calib::identify::Analysis;
use crate::calib::inner_split::FoldKind;
use crate::calib::metrics::Metrics;
use crate::calib::params::{AnchorPer, Measurement, Placement, Zero};
use crate::calib::params::{Layout, ModelKind};
use crate::calib::pipeline::{Calibration, FoldResult, MethodRun};
use crate::calib::truth::Truth;
use crate::calib::xyz_check::XyzVerdict;
use cablecal_model::robot::RobotFile;
use std::fmt::Write;

/// A table row: its label and how it reads a metric.
type Row = (&'static str, fn(&Metrics) -> f64);

fn pick(m: &super::MethodSummary, test: bool) -> Option<Metrics> {
    if test { m.test } else { Some(m.train) }
}

/// The position model line: which one, and what the check of the inputs' x, y, z found
/// (nothing when the inputs have none).
pub fn position_text(cal: &Calibration) -> String {
    let Some(c) = &cal.xyz_check else {
        return String::new();
    };
    let figures = format!(
        "{:.3} mm RMS from the controller table's flange, {:.3} mm expected from the \
         rounding of joints ({}) and x, y, z ({})",
        c.rms_mm,
        c.expected_mm,
        steps(&c.joint_step_deg, "°"),
        steps(&[c.xyz_step_mm], " mm"),
    );
    let reason = match (cal.anchor_xyz, c.verdict) {
        (true, XyzVerdict::Used) => {
            "x, y, z stand in for the joints' lost precision; --position-model kinematic \
             for the joints alone"
        }
        (true, _) => "as asked",
        // Unanchored with usable x, y, z only when the kinematic model was asked for, and
        // then there is no check to report.
        (false, XyzVerdict::Used | XyzVerdict::Missing) => return String::new(),
        (false, XyzVerdict::PreciseJoints) => {
            "x, y, z not used: the joints are not rounded enough for them to help"
        }
        (false, XyzVerdict::Inconsistent) if c.rms_mm < c.expected_mm => {
            "x, y, z not used: they agree with the controller's DH table at the recorded \
             joints better than the joints' apparent rounding predicts, so the joints may \
             not be rounded as their values suggest"
        }
        (false, XyzVerdict::Inconsistent) => {
            "x, y, z not used: they disagree with the controller's DH table at the recorded \
             joints more than rounding explains (another table or tool frame? a calibrated \
             robot file needs its [[controller_joint]] table)"
        }
    };
    let name = if cal.anchor_xyz {
        "xyz-anchored"
    } else {
        "kinematic"
    };
    format!("Position model: {name} ({reason}); {figures}\n\n")
}

/// Rounding steps as text: `0.1°` when all agree, else each; `none` for 0.
fn steps(values: &[f64], unit: &str) -> String {
    let one = |v: f64| {
        if v > 0.0 {
            format!("{v}{unit}")
        } else {
            "none".to_string()
        }
    };
    match values.first() {
        Some(&v) if values.iter().all(|&w| w == v) => one(v),
        _ => values
            .iter()
            .map(|&v| one(v))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// Table II: rows RMSE / STD / MAX (and the true SD), columns "before" and each method, for
/// the test set (or the training set when there is none) and the training set.
pub fn metrics_table(summary: &Summary, folds: usize) -> String {
    let mut out = String::new();
    let cols: Vec<&super::MethodSummary> = std::iter::once(&summary.before)
        .chain(summary.methods.iter())
        .collect();
    let has_test = summary.before.test.is_some();
    let sets: &[(bool, &str)] = if has_test {
        &[(true, "test"), (false, "train")]
    } else {
        &[(false, "train")]
    };
    for &(test, label) in sets {
        let _ = writeln!(
            out,
            "Accuracy on the {label} set (mm, mean over {folds} fold{})",
            if folds == 1 { "" } else { "s" }
        );
        let rows: [Row; 4] = [
            ("RMSE", |m| m.rmse),
            ("STD (paper)", |m| m.std_paper),
            ("MAX", |m| m.max),
            ("SD (true)", |m| m.std),
        ];
        let mut cells: Vec<Cells<'_>> = rows
            .iter()
            .map(|&(name, f)| -> Cells<'_> {
                (name, Box::new(move |c| pick(c, test).map(|m| f(&m))))
            })
            .collect();
        if test && folds > 1 {
            cells.push(("RMSE sd", Box::new(|c| Some(c.rmse_spread))));
        }
        write_columns(&mut out, &cols, &cells);
        out.push('\n');
    }
    out
}

/// The orientation metrics of a `pose` calibration (degrees): the mean over folds of the
/// test RMSE and MAX, and the pooled test figures. Empty for other measurements and for a
/// calibration without test points.
pub fn orientation_table(summary: &Summary, folds: usize) -> String {
    let cols: Vec<&super::MethodSummary> = std::iter::once(&summary.before)
        .chain(summary.methods.iter())
        .collect();
    if cols.iter().all(|c| c.orientation_test.is_none()) {
        return String::new();
    }
    let mut out = format!(
        "Orientation on the test set (deg, mean over {folds} fold{}; pooled over every held-out point)\n",
        if folds == 1 { "" } else { "s" }
    );
    let cells: [Cells<'_>; 4] = [
        ("RMSE", Box::new(|c| c.orientation_test.map(|m| m.rmse))),
        ("MAX", Box::new(|c| c.orientation_test.map(|m| m.max))),
        (
            "pooled RMSE",
            Box::new(|c| c.orientation_pooled.map(|m| m.rmse)),
        ),
        (
            "pooled MAX",
            Box::new(|c| c.orientation_pooled.map(|m| m.max)),
        ),
    ];
    write_columns(&mut out, &cols, &cells);
    out.push('\n');
    out
}

/// A table row: its label and its value in each column (`None` prints as `-`).
type Cells<'a> = (
    &'static str,
    Box<dyn Fn(&super::MethodSummary) -> Option<f64> + 'a>,
);

/// The header (`metric` and every column's method) and the rows of a method table.
fn write_columns(out: &mut String, cols: &[&super::MethodSummary], rows: &[Cells<'_>]) {
    let _ = write!(out, "{:<12}", "metric");
    for c in cols {
        let _ = write!(out, "{:>11}", c.method.map_or("before", |m| m.name()));
    }
    out.push('\n');
    for (name, f) in rows {
        let _ = write!(out, "{name:<12}");
        for c in cols {
            match f(c) {
                Some(v) => {
                    let _ = write!(out, "{v:>11.4}");
                }
                None => {
                    let _ = write!(out, "{:>11}", "-");
                }
            }
        }
        out.push('\n');
    }
}

/// Table III: iterations (total and to converge, by the 1% rule) and seconds per method.
pub fn timing_table(summary: &Summary) -> String {
    let mut out = String::from(
        "Convergence and time (mean per fold; to converge: first iteration after which the training RMSE stays within 1% of its final value)\n",
    );
    let _ = writeln!(
        out,
        "{:<5}{:<12}{:>12}{:>12}{:>14}",
        "", "method", "iterations", "to converge", "seconds"
    );
    for m in &summary.methods {
        let _ = writeln!(
            out,
            "{:<5}{:<12}{:>12.1}{:>12.1}{:>14.6}",
            m.method.map_or(String::new(), |m| m.label()),
            m.method.map_or("", |m| m.name()),
            m.iterations,
            m.iterations_to_converge,
            m.seconds
        );
    }
    out.push('\n');
    out
}

/// Table IV: the DH table (and beta for Hayati links) of a parameter vector, then the cell.
pub fn dh_table(layout: &Layout, x: &[f64], title: &str) -> String {
    let mut out = format!("{title}\n");
    let _ = writeln!(
        out,
        "{:<6}{:>12}{:>12}{:>12}{:>12}{:>10}",
        "joint", "alpha/deg", "a/mm", "d/mm", "theta/deg", "beta/deg"
    );
    for i in 0..layout.links() {
        let v = |k| x[layout.link_param(i, k)];
        let _ = writeln!(
            out,
            "{:<6}{:>12.4}{:>12.4}{:>12.4}{:>12.4}{:>10.4}",
            i + 1,
            v(0).to_degrees(),
            v(1),
            v(2),
            v(3).to_degrees(),
            v(4).to_degrees()
        );
    }
    if layout.measurement().placement() == Placement::Setup {
        out.push_str(&tracker_cell(layout, x));
        return out;
    }
    out.push_str(&anchor_cell(layout, x));
    out.push('\n');
    out
}

/// The anchored cell of Table IV: every anchor, the tool point and the fitted zeros.
fn anchor_cell(layout: &Layout, x: &[f64]) -> String {
    let mut out = String::new();
    let t = layout.tool(x);
    let m = layout.measurement();
    // An anchor per recording (a cable) or per session (a ball-bar's fixed ball).
    let per = match m.anchors() {
        AnchorPer::Recording => "recording",
        AnchorPer::Session => "session",
    };
    for r in 0..layout.anchors() {
        let a = layout.anchor_at(x, r);
        let which = if r == 0 {
            String::new()
        } else {
            format!(" of {per} {}", r + 1)
        };
        let _ = writeln!(
            out,
            "anchor P0{which} (mm): [{:.4}, {:.4}, {:.4}]",
            a.x, a.y, a.z
        );
    }
    let _ = writeln!(out, "tool (mm):      [{:.4}, {:.4}, {:.4}]", t.x, t.y, t.z);
    // A known zero is no result.
    let offsets = if m.zero() == Zero::Fitted {
        layout.sessions()
    } else {
        0
    };
    for s in 0..offsets {
        let _ = writeln!(
            out,
            "offset session {s} (mm): {:.4}",
            x[layout.offset_index(s)]
        );
    }
    out
}

/// The tracker cell of Table IV: the target in the flange and every setup's base origin in
/// its tracker's frame (the rotations are in the JSON).
fn tracker_cell(layout: &Layout, x: &[f64]) -> String {
    let t = layout.tool(x);
    let mut out = format!(
        "target in the flange (mm): [{:.4}, {:.4}, {:.4}]\n",
        t.x, t.y, t.z
    );
    for s in 0..layout.sessions() {
        let (_, u) = layout.setup_transform(x, s);
        let _ = writeln!(
            out,
            "setup {s}: robot base origin in the tracker frame (mm): [{:.4}, {:.4}, {:.4}]",
            u.x, u.y, u.z
        );
    }
    out.push('\n');
    out
}

/// Identifiability summary: structural rank, the data's condition number, and the
/// combinations that cannot be identified.
pub fn identifiability_text(
    structural: &Analysis,
    data: &Analysis,
    layout: &Layout,
    free: &[usize],
) -> String {
    let mut out = String::from("Identifiability\n");
    let _ = writeln!(
        out,
        "structural rank {} of {} candidate parameters (wide random poses; condition number of the free set {:.3e})",
        structural.rank,
        structural.parameters.len(),
        structural.condition_number
    );
    let names: Vec<&str> = free
        .iter()
        .map(|&j| layout.params()[j].name.as_str())
        .collect();
    let _ = writeln!(
        out,
        "free parameters ({}): {}",
        names.len(),
        names.join(" ")
    );
    let _ = writeln!(
        out,
        "condition number of the free set on the training data: {:.3e}",
        data.condition_number
    );
    if !structural.pinned.is_empty() {
        let what = layout.measurement().description();
        let _ = writeln!(
            out,
            "held at nominal, because {what} cannot tell them apart from the free ones:"
        );
        for p in &structural.pinned {
            let _ = writeln!(out, "  {}", p.describe());
        }
    }
    out.push('\n');
    out
}

/// The identified parameters with their standard deviations (the uncertainty of Table IV's
/// values), the strong correlations, and what they predict at new poses.
pub fn uncertainty_table(layout: &Layout, nominal: &[f64], run: &MethodRun) -> String {
    let Some(u) = &run.uncertainty else {
        return String::new();
    };
    let mut out = format!(
        "Uncertainty of the identified parameters, {} (first fold; 1 sigma)\n",
        run.method.name()
    );
    let _ = writeln!(
        out,
        "{:<14}{:>14}{:>14}{:>12}  unit",
        "parameter", "value", "deviation", "sigma"
    );
    for (&j, &s) in u.free.iter().zip(&u.sigma) {
        let _ = writeln!(
            out,
            "{:<14}{:>14.4}{:>14.4}{:>12.4}  {}",
            layout.params()[j].name,
            layout.display_value(j, &run.x),
            layout.display_value(j, &run.x) - layout.display_value(j, nominal),
            s * layout.display_scale(j),
            layout.unit(j)
        );
    }
    for &(a, b, r) in u.correlations.iter().take(8) {
        let _ = writeln!(
            out,
            "correlated: {} and {} (r = {r:+.3})",
            layout.params()[u.free[a]].name,
            layout.params()[u.free[b]].name
        );
    }
    if let Some(p) = &run.prediction {
        let _ = writeln!(
            out,
            "predicted position uncertainty of the measured point at random poses within the limits: {:.4} mm (3-D RMS), {:.4} mm per axis",
            p.position_sigma_mm, p.position_sigma_axis_mm
        );
    }
    out.push('\n');
    out
}

/// How the model was chosen.
pub fn selection_text(fold: &FoldResult, base: ModelKind) -> String {
    let chosen = fold.candidate.describe(base);
    let Some(sel) = &fold.selection else {
        return format!("Model: {chosen} (given)\n\n");
    };
    let mut out = format!("Model selection (first fold): {}\n", sel.criterion);
    let _ = writeln!(
        out,
        "  {:<40} held-out RMSE {:.4} mm",
        "nominal robot (setup fitted)",
        sel.nominal.pooled_rmse()
    );
    for (k, s) in sel.scored.iter().enumerate() {
        let mark = if k == sel.chosen { "*" } else { " " };
        let mut notes = Vec::new();
        if s.implausible > 0 {
            notes.push(format!("{} implausible", s.implausible));
        }
        if !s.is_stable() {
            notes.push("unstable across folds".to_string());
        }
        let _ = writeln!(
            out,
            "{mark} {:<40} held-out RMSE {:.4} ± {:.4} mm{}",
            s.candidate.describe(base),
            s.rmse(),
            s.standard_error(),
            if notes.is_empty() {
                String::new()
            } else {
                format!(" ({})", notes.join(", "))
            }
        );
    }
    if fold.nominal {
        let _ = writeln!(
            out,
            "verdict: nominal, the nominal robot with its setup is returned: {}\n",
            sel.verdict.reason()
        );
    } else {
        let _ = writeln!(out, "chosen: {chosen} ({})\n", sel.verdict.reason());
    }
    out
}

/// The headline a user reads: the expected error at poses like the recorded ones and in
/// regions (or recordings) the fit never saw, for the first method of the first fold.
pub fn headline_text(fold: &FoldResult, measurement: Measurement) -> String {
    let (Some(run), Some(sel)) = (fold.runs.first(), &fold.selection) else {
        return String::new();
    };
    let what = measurement.error_name();
    let like = run.after.test.unwrap_or(run.after.train).rmse;
    let place = match sel.kind {
        FoldKind::Recordings => "on another recording",
        FoldKind::Groups => "on unseen pose groups",
        FoldKind::Regions => "on unseen regions",
    };
    format!(
        "Expected {what} ({}): on poses like these {like:.4} mm; {place} {:.4} mm\n\n",
        run.method.name(),
        sel.unseen_rmse(fold.nominal)
    )
}

/// The true position error of each kinematic method, where the truth is known (a
/// simulated cell, `--synthetic`); empty otherwise.
pub fn truth_text(cal: &Calibration, robot: &RobotFile, truth: &Truth) -> String {
    let rows: Vec<(String, TruthDoc)> = (0..cal.folds[0].runs.len())
        .filter_map(|k| {
            let doc = super::json::truth_of(cal, k, robot, truth)?;
            Some((cal.folds[0].runs[k].method.name().to_string(), doc))
        })
        .collect();
    let Some((_, first)) = rows.first() else {
        return String::new();
    };
    let mut out = format!(
        "True position error of the cable point (the simulation's truth, never fitted; {} random poses within the joint limits, mm)\n",
        first.poses
    );
    let _ = writeln!(out, "{:<12}{:>10}{:>10}", "", "RMS", "MAX");
    let _ = writeln!(
        out,
        "{:<12}{:>10.4}{:>10.4}",
        "nominal", first.nominal_position_rmse_mm, first.nominal_position_max_mm
    );
    for (name, doc) in &rows {
        let _ = writeln!(
            out,
            "{name:<12}{:>10.4}{:>10.4}",
            doc.position_rmse_mm, doc.position_max_mm
        );
    }
    out.push('\n');
    out
}

/// Pooled test metrics over every fold, for splits with several folds.
pub fn pooled_text(summary: &Summary, folds: usize) -> String {
    if folds < 2 || summary.before.pooled_test.is_none() {
        return String::new();
    }
    let mut out = format!("Pooled over the held-out points of all {folds} folds (mm)\n");
    let _ = writeln!(
        out,
        "{:<12}{:>10}{:>10}{:>25}",
        "", "RMSE", "MAX", "folds worse than before"
    );
    for m in std::iter::once(&summary.before).chain(&summary.methods) {
        if let Some(p) = m.pooled_test {
            let _ = writeln!(
                out,
                "{:<12}{:>10.4}{:>10.4}{:>25}",
                m.method.map_or("before", |x| x.name()),
                p.rmse,
                p.max,
                if m.method.is_some() {
                    m.folds_worse_than_before.to_string()
                } else {
                    "-".into()
                }
            );
        }
    }
    out.push('\n');
    out
}

/// The result on a separate recording (`--validate`).
pub fn validation_text(fold: &FoldResult) -> String {
    let mut out = String::new();
    for run in &fold.runs {
        if let Some(v) = &run.validation {
            if out.is_empty() {
                let refitted = match v.after.refitted.as_slice() {
                    [] => "nothing refitted".to_string(),
                    names => format!("refitted: {}", names.join(", ")),
                };
                out = format!(
                    "Validation on the separate recording ({} points; robot held, {refitted})\n",
                    v.points
                );
            }
            let _ = writeln!(
                out,
                "{:<12} RMSE {:.4} mm (MAX {:.4}); nominal robot: {:.4} mm (MAX {:.4})",
                run.method.name(),
                v.after.metrics.rmse,
                v.after.metrics.max,
                v.before.metrics.rmse,
                v.before.metrics.max
            );
            if let (Some(a), Some(b)) = (v.after.orientation, v.before.orientation) {
                let _ = writeln!(
                    out,
                    "{:<12} orientation RMSE {:.4} deg (MAX {:.4}); nominal robot: {:.4} deg (MAX {:.4})",
                    "", a.rmse, a.max, b.rmse, b.max
                );
            }
        }
    }
    if !out.is_empty() {
        out.push('\n');
    }
    out
}

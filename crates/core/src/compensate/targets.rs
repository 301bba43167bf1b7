//! The targets a compensation reads (joint angles from a CSV file, or the `jointtarget`
//! declarations of a RAPID module) and the files it writes (a CSV of corrections and the
//! RAPID module with the corrected targets under their original names).

use super::Compensated;
use cablecal_export::joints_csv::{JointCsvError, joint_rows};
use cablecal_export::rapid::{self, JointTarget, RapidName, unique_names};

/// A target is met when the corrected joints leave less than this, mm.
pub const MET_MM: f64 = 1e-6;

/// Whether the correction of a target put the point where it was meant to be.
pub fn is_met(r: &Compensated) -> bool {
    r.converged && r.residual_mm.is_finite() && r.residual_mm <= MET_MM
}

/// One target to compensate.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub name: String,
    /// Robot axes, degrees.
    pub joints_deg: Vec<f64>,
    /// External axes of a RAPID target, kept as they were.
    pub external: Vec<f64>,
}

/// Targets that cannot be read: the message names the file and line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct TargetError(pub String);

/// Whether `name` is a RAPID module (`.mod`, `.modx`, `.prg`, `.sys`) rather than CSV.
pub fn is_rapid(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    [".mod", ".modx", ".prg", ".sys"]
        .iter()
        .any(|e| lower.ends_with(e))
}

/// The jointtargets of a RAPID module, each with `joints` robot axes (see
/// [`rapid::robot_axes`] for robots of other than six).
pub fn rapid_targets(text: &str, origin: &str, joints: usize) -> Result<Vec<Target>, TargetError> {
    let parsed =
        rapid::parse_joint_targets(text, origin).map_err(|e| TargetError(e.to_string()))?;
    parsed
        .into_iter()
        .map(|t| {
            let t = rapid::robot_axes(&t, joints)
                .map_err(|m| TargetError(format!("{origin}:{}: {m}", t.line)))?;
            Ok(Target {
                name: t.name.to_string(),
                joints_deg: t.joints_deg,
                external: t.external,
            })
        })
        .collect()
}

/// Targets from CSV: `,` or `;` (then with decimal commas), `#` comments, an optional
/// header row; each row is an optional name followed by `joints` angles in degrees
/// (unnamed rows are called `row_LINE`). The plan CSV of `acquire plan --export` reads as is.
pub fn csv_targets(text: &str, origin: &str, joints: usize) -> Result<Vec<Target>, TargetError> {
    let expected = |line: u64, text: &str| {
        TargetError(format!(
            "{origin}:{line}: expected {joints} joint angles in degrees (optionally after a name), found {text:?}"
        ))
    };
    let rows = joint_rows(text, true).map_err(|e| match e {
        JointCsvError::NotCsv { line, message } => {
            TargetError(format!("{origin}:{line}: not CSV: {message}"))
        }
        JointCsvError::NotNumbers { line, text } => expected(line, &text),
    })?;
    let mut out = Vec::with_capacity(rows.len());
    for row in rows {
        if row.values.len() != joints || !row.values.iter().all(|v| v.is_finite()) {
            let mut fields: Vec<String> = row.name.iter().cloned().collect();
            fields.extend(row.values.iter().map(f64::to_string));
            return Err(expected(row.line, &fields.join(",")));
        }
        out.push(Target {
            name: row.name.unwrap_or_else(|| format!("row_{}", row.line)),
            joints_deg: row.values,
            external: Vec::new(),
        });
    }
    if out.is_empty() {
        return Err(TargetError(format!("{origin}: no targets")));
    }
    Ok(out)
}

fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// The RAPID identifier of every target, in order ([`unique_names`]: a name RAPID cannot
/// take is made into one, and names that clash without regard to case are numbered).
pub fn rapid_names(targets: &[Target]) -> Vec<RapidName> {
    let names: Vec<&str> = targets.iter().map(|t| t.name.as_str()).collect();
    unique_names(&names)
}

/// The corrections as CSV: target, corrected joints and their change (degrees), the
/// position correction and what is left (mm), the orientation left (degrees), which
/// joints the corrected target puts outside their limits, whether the target was met, and
/// the name it has in the RAPID module (`names`, from [`rapid_names`]).
pub fn corrections_csv(targets: &[Target], results: &[Compensated], names: &[RapidName]) -> String {
    let joints = targets.first().map_or(0, |t| t.joints_deg.len());
    let mut head = vec!["target".to_string()];
    head.extend((1..=joints).map(|j| format!("q{j}_deg")));
    head.extend((1..=joints).map(|j| format!("dq{j}_deg")));
    head.extend(
        [
            "correction_mm",
            "residual_mm",
            "orientation_residual_deg",
            "outside_limits",
            "met",
            "rapid_name",
        ]
        .map(String::from),
    );
    let mut w = csv::Writer::from_writer(Vec::new());
    let _ = w.write_record(&head);
    for ((t, r), id) in targets.iter().zip(results).zip(names) {
        let mut row = vec![t.name.clone()];
        row.extend(r.q.iter().map(|v| fixed(v.to_degrees(), 9)));
        row.extend(r.dq.iter().map(|v| fixed(v.to_degrees(), 9)));
        row.push(fixed(r.correction_mm, 6));
        row.push(fixed(r.residual_mm, 9));
        row.push(fixed(r.orientation_residual_deg, 9));
        let outside: Vec<String> = r
            .outside_limits
            .iter()
            .map(|j| format!("q{}", j + 1))
            .collect();
        row.push(outside.join(" "));
        row.push(is_met(r).to_string());
        row.push(id.to_string());
        let _ = w.write_record(&row);
    }
    String::from_utf8_lossy(&w.into_inner().unwrap_or_default()).into_owned()
}

/// What becomes of a target the correction could not meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Unmet {
    /// Written with the best correction found (as it was, if that is not a number), after
    /// a comment that says so.
    #[default]
    Mark,
    /// Left out of the module.
    Skip,
}

/// Whether the corrected joints are numbers at all.
fn finite(r: &Compensated) -> bool {
    r.q.iter().all(|v| v.is_finite())
}

/// The note of a target in the module, if it needs one.
fn target_note(t: &Target, r: &Compensated) -> Option<String> {
    if !is_met(r) {
        let kept = match finite(r) {
            true => "the best correction found is written",
            false => "the correction failed; the target is written as it was",
        };
        return Some(format!(
            "{}: NOT MET: the calibrated arm misses the point by {:.3e} mm from here; {kept}",
            t.name, r.residual_mm
        ));
    }
    if r.outside_limits.is_empty() {
        return None;
    }
    let joints: Vec<String> = r
        .outside_limits
        .iter()
        .map(|j| (j + 1).to_string())
        .collect();
    Some(format!(
        "{}: outside the limits of joint {} after correction",
        t.name,
        joints.join(", ")
    ))
}

/// The corrected targets as a RAPID module under their RAPID names (`names`, from
/// [`rapid_names`]). A
/// target the correction pushes outside a joint limit keeps its corrected value and is
/// marked; one it cannot meet is written as it was, marked, or left out (`unmet`).
pub fn corrected_module(
    name: &RapidName,
    header: &[String],
    targets: &[Target],
    results: &[Compensated],
    names: &[RapidName],
    unmet: Unmet,
) -> Result<String, TargetError> {
    let corrected: Vec<JointTarget> = targets
        .iter()
        .zip(results)
        .zip(names)
        .filter(|((_, r), _)| unmet == Unmet::Mark || is_met(r))
        .map(|((t, r), id)| JointTarget {
            name: id.clone(),
            joints_deg: match finite(r) {
                true => r.q.iter().map(|v| v.to_degrees()).collect(),
                false => t.joints_deg.clone(),
            },
            external: t.external.clone(),
            line: 0,
            note: target_note(t, r),
        })
        .collect();
    rapid::module(name, header, &corrected, None).map_err(TargetError)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_targets_with_and_without_names_and_the_plan_export_format() {
        let t = csv_targets("# plan\nq1,q2,q3\n1,2,3\n4.5,5,6\n", "p.csv", 3).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[1].joints_deg, [4.5, 5.0, 6.0]);
        assert_eq!(t[0].name, "row_3");
        let t = csv_targets("name;q1;q2\nhome;0;1,5\n", "p.csv", 2).unwrap();
        assert_eq!((t[0].name.as_str(), t[0].joints_deg[1]), ("home", 1.5));
        let e = csv_targets("q1,q2\n1,2\n1,x\n", "p.csv", 2).unwrap_err();
        assert!(e.0.starts_with("p.csv:3: expected 2 joint angles"), "{e}");
        let e = csv_targets("q1,q2\n", "p.csv", 2).unwrap_err();
        assert!(e.0.contains("no targets"), "{e}");
    }

    #[test]
    fn rapid_targets_need_the_robots_axis_count() {
        let text =
            "MODULE m\nCONST jointtarget a:=[[1,2,3,4,5,6],[9E9,9E9,9E9,9E9,9E9,9E9]];\nENDMODULE";
        assert_eq!(rapid_targets(text, "m.mod", 6).unwrap()[0].name, "a");
        // Seven axes: the seventh is the first external axis, here none.
        let seven = rapid_targets(text, "m.mod", 7).unwrap();
        assert_eq!(seven[0].joints_deg.len(), 7);
        assert_eq!(seven[0].external.len(), 5);
        // Four: the robot axes beyond four must be 9E9.
        let e = rapid_targets(text, "m.mod", 4).unwrap_err();
        assert!(e.0.starts_with("m.mod:2: a sets robot axes beyond"), "{e}");
        assert!(is_rapid("X.MOD") && is_rapid("a.prg") && !is_rapid("a.csv"));
    }
}

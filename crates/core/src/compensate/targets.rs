//! The targets a compensation reads (joint angles from a CSV file, or the `jointtarget`
//! declarations of a RAPID module) and the files it writes (a CSV of corrections and the
//! RAPID module with the corrected targets under their original names).

use super::Compensated;
use cablecal_export::joints_csv::{JointCsvError, joint_rows};
use cablecal_export::rapid::{self, JointTarget};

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

/// The jointtargets of a RAPID module, each with `joints` robot axes.
pub fn rapid_targets(text: &str, origin: &str, joints: usize) -> Result<Vec<Target>, TargetError> {
    let parsed =
        rapid::parse_joint_targets(text, origin).map_err(|e| TargetError(e.to_string()))?;
    parsed
        .into_iter()
        .map(|t| {
            if t.joints_deg.len() != joints {
                return Err(TargetError(format!(
                    "{origin}:{}: {} has {} robot axes, the robot has {joints}",
                    t.line,
                    t.name,
                    t.joints_deg.len()
                )));
            }
            Ok(Target {
                name: t.name,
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

/// The corrections as CSV: target, corrected joints and their change (degrees), the
/// position correction and what is left (mm), the orientation left (degrees), and which
/// joints the corrected target puts outside their limits.
pub fn corrections_csv(targets: &[Target], results: &[Compensated]) -> String {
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
        ]
        .map(String::from),
    );
    let mut w = csv::Writer::from_writer(Vec::new());
    let _ = w.write_record(&head);
    for (t, r) in targets.iter().zip(results) {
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
        let _ = w.write_record(&row);
    }
    String::from_utf8_lossy(&w.into_inner().unwrap_or_default()).into_owned()
}

/// The corrected targets as a RAPID module under their original names; a target the
/// correction pushes outside a joint limit keeps its corrected value and is marked.
pub fn corrected_module(
    name: &str,
    header: &[String],
    targets: &[Target],
    results: &[Compensated],
) -> String {
    let corrected: Vec<JointTarget> = targets
        .iter()
        .zip(results)
        .map(|(t, r)| JointTarget {
            name: t.name.clone(),
            joints_deg: r.q.iter().map(|v| v.to_degrees()).collect(),
            external: t.external.clone(),
            line: 0,
        })
        .collect();
    let mut header = header.to_vec();
    for (t, r) in targets.iter().zip(results) {
        if !r.outside_limits.is_empty() {
            let joints: Vec<String> = r
                .outside_limits
                .iter()
                .map(|j| format!("{}", j + 1))
                .collect();
            header.push(format!(
                "{}: outside the limits of joint {} after correction",
                t.name,
                joints.join(", ")
            ));
        }
    }
    rapid::module(name, &header, &corrected, None)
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
        let e = rapid_targets(text, "m.mod", 7).unwrap_err();
        assert!(e.0.starts_with("m.mod:2: a has 6 robot axes"), "{e}");
        assert!(is_rapid("X.MOD") && is_rapid("a.prg") && !is_rapid("a.csv"));
    }
}

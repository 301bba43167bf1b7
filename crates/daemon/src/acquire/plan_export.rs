//! `acquire plan --export`: the pose plan a run would measure, as CSV (read back unchanged
//! by `acquire --poses`) or as a RAPID module of `CONST jointtarget` declarations and a
//! routine that visits them with `MoveAbsJ`, to check reach and collisions in RobotStudio
//! before the first real run.

use crate::error::AcquireError;
use cablecal_export::rapid::{JointTarget, RapidName, Visit, comment_text, module};
use std::path::Path;

/// A plan as `acquire` would run it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanPreview {
    /// Joint angles in degrees, in run order.
    pub poses: Vec<Vec<f64>>,
    /// The pose group of each pose.
    pub groups: Vec<usize>,
    /// The configuration the plan came from.
    pub origin: String,
    /// The robot file's name.
    pub robot: String,
    /// The robot time the plan is predicted to take from the zero pose, s.
    pub predicted_s: f64,
    /// The position sigma an `i-optimal` plan predicts once measured, mm.
    pub sigma_mm: Option<f64>,
}

impl PlanPreview {
    fn describe(&self) -> String {
        format!(
            "Pose plan of acquire (cablecal {}): {} poses of {} from {}, joint angles in degrees, in run order",
            env!("CARGO_PKG_VERSION"),
            self.poses.len(),
            self.robot,
            self.origin
        )
    }

    /// What the plan is predicted to cost and give: its robot time and, for an
    /// `i-optimal` plan, the position sigma.
    pub fn prediction(&self) -> String {
        let minutes = self.predicted_s / 60.0;
        match self.sigma_mm {
            Some(s) => format!(
                "predicted robot time {minutes:.1} min; predicted position sigma {s:.4} mm (RMS over random poses within the joint limits)"
            ),
            None => format!("predicted robot time {minutes:.1} min"),
        }
    }
}

/// The plan as CSV: comment lines, a `q1,...,qN` header, one pose per line, each angle
/// written so that it reads back to the same number.
pub fn to_csv(plan: &PlanPreview) -> String {
    let joints = plan.poses.first().map_or(0, Vec::len);
    let mut out = format!(
        "# {}.\n# {}.\n# Read back unchanged by `acquire --poses FILE --points {}`.\n",
        comment_text(&plan.describe()),
        comment_text(&plan.prediction()),
        plan.poses.len()
    );
    let header: Vec<String> = (1..=joints).map(|j| format!("q{j}")).collect();
    out.push_str(&header.join(","));
    out.push('\n');
    for q in &plan.poses {
        let row: Vec<String> = q.iter().map(|v| format!("{v}")).collect();
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

/// The plan as the RAPID module `CalibPlan`: targets `cal_0001`, ... and the routine
/// `VisitPlan` that moves to each in turn (`v200`, `fine`, `tool0`).
pub fn to_rapid(plan: &PlanPreview) -> Result<String, AcquireError> {
    let targets: Vec<JointTarget> = plan
        .poses
        .iter()
        .enumerate()
        .map(|(k, q)| JointTarget {
            name: RapidName::sanitised(&format!("cal_{:04}", k + 1)),
            joints_deg: q.clone(),
            external: Vec::new(),
            line: 0,
            note: None,
        })
        .collect();
    let groups = plan.groups.iter().max().map_or(0, |g| g + 1);
    let header = [
        plan.describe(),
        format!("{}.", plan.prediction()),
        format!("{groups} pose groups; VisitPlan moves through every target with MoveAbsJ."),
    ];
    let id = RapidName::sanitised;
    let visit = Visit {
        routine: id("VisitPlan"),
        speed: id("v200"),
        zone: id("fine"),
        tool: id("tool0"),
    };
    module(&id("CalibPlan"), &header, &targets, Some(&visit))
        .map_err(|e| AcquireError::bad(format!("the plan as RAPID: {e}")))
}

/// `plan` in the format the extension of `path` names (`.csv` or `.mod`); the caller
/// writes it.
pub fn render(plan: &PlanPreview, path: &Path) -> Result<String, AcquireError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("csv") => Ok(to_csv(plan)),
        Some("mod") => to_rapid(plan),
        _ => Err(AcquireError::bad(format!(
            "--export {}: the file name must end in .csv or .mod",
            path.display()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cablecal_export::rapid::parse_joint_targets;

    fn plan() -> PlanPreview {
        PlanPreview {
            poses: vec![vec![0.1 + 0.2, -45.0, 12.345678901234, 0.0, 30.0, -1e-7]; 3],
            groups: vec![0, 1, 1],
            origin: "sim.toml".into(),
            robot: "IRB 120".into(),
            predicted_s: 754.0,
            sigma_mm: Some(0.0031),
        }
    }

    #[test]
    fn the_csv_holds_every_angle_exactly() {
        let text = to_csv(&plan());
        let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
        assert_eq!(rows[0], "q1,q2,q3,q4,q5,q6");
        let back: Vec<f64> = rows[1].split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(back, plan().poses[0]);
        assert_eq!(rows.len(), 4);
    }

    #[test]
    fn the_rapid_module_declares_and_visits_every_pose() {
        let text = to_rapid(&plan()).unwrap();
        let targets = parse_joint_targets(&text, "CalibPlan.mod").unwrap();
        assert_eq!(targets.len(), 3);
        assert_eq!(targets[2].name.as_str(), "cal_0003");
        for (t, q) in targets.iter().zip(&plan().poses) {
            for (a, b) in t.joints_deg.iter().zip(q) {
                assert!((a - b).abs() <= 5e-7, "{a} vs {b}");
            }
        }
        assert_eq!(text.matches("MoveAbsJ cal_").count(), 3);
        assert!(text.contains("PROC VisitPlan()") && text.contains("2 pose groups"));
        assert!(
            text.contains("predicted robot time 12.6 min; predicted position sigma 0.0031 mm"),
            "{text}"
        );
        assert!(to_csv(&plan()).contains("# predicted robot time 12.6 min"));
    }

    #[test]
    fn a_robot_name_cannot_break_out_of_a_comment() {
        let evil = PlanPreview {
            robot: "Cell A\n  PROC main()\n  ENDPROC\n".into(),
            ..plan()
        };
        let text = to_rapid(&evil).unwrap();
        cablecal_export::rapid::check_module(&text).unwrap();
        let procs = text.lines().filter(|l| l.trim_start().starts_with("PROC "));
        assert_eq!(procs.count(), 1, "{text}");
        let csv = to_csv(&evil);
        assert!(csv.lines().take(2).all(|l| l.starts_with('#')), "{csv}");
    }

    #[test]
    fn other_extensions_are_refused() {
        let e = render(&plan(), Path::new("/nonexistent/plan.txt")).unwrap_err();
        assert!(e.to_string().contains(".csv or .mod"), "{e}");
    }
}

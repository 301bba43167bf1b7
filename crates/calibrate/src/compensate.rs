//! `calibrate compensate`: corrected joint targets for a calibrated robot.

use super::write_text;
use crate::error::{Error, Result, bad};
use cablecal_core::compensate::document::{
    CompensationReport, CompensationSummary, Setting, compensation_report,
};
use cablecal_core::compensate::targets::{self, Target, Unmet, is_met};
use cablecal_core::compensate::{Compensated, Compensator, ORIENTATION_WEIGHT_MM};
use cablecal_export::rapid::{RapidName, decode_text};
use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};
use std::path::PathBuf;

/// What a cable calibration cannot correct, said with every compensation.
const UNSEEN: &str = "a cable calibration measures distances from one anchor to one point on the flange: \
the arm's rotation about the base axis (joint 1's zero) and its height along it are absorbed by the anchor and \
stay as nominal, and the tool orientation of the calibrated model is inferred from its geometry, never measured";

#[derive(Debug, clap::Args)]
pub(crate) struct CompensateArgs {
    /// Targets: CSV files of joint angles in degrees (an optional name column first; the
    /// plan CSV of `acquire plan --export` reads as is) or RAPID modules (.mod, .modx,
    /// .prg, .sys), whose jointtarget declarations are read.
    #[arg(required = true)]
    targets: Vec<PathBuf>,
    /// The calibrated robot file (`calibrate --output`).
    #[arg(long)]
    robot: PathBuf,
    /// The nominal robot file the controller uses (default: the controller's table that
    /// `calibrate --output` records in the calibrated file, else the built-in IRB 120).
    #[arg(long)]
    nominal: Option<PathBuf>,
    /// The point the targets mean, in flange coordinates, mm, the same on the nominal and
    /// the calibrated side (default: the calibrated file's `[cable] tool_mm`, the cable
    /// point: the only point a cable calibration has measured).
    #[arg(
        long,
        value_name = "X,Y,Z",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    tool: Option<Vec<f64>>,
    /// Write the corrections as CSV here (default: standard output, or none with --json).
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Print the corrections and their summary as one JSON document on standard output
    /// (schema: docs/schema/compensation.schema.json) instead of the CSV.
    #[arg(long)]
    json: bool,
    /// Write the corrected targets as a RAPID module here, under their names (a name RAPID
    /// cannot take is made into one, the CSV's `rapid_name` column says which).
    #[arg(long, value_name = "FILE.mod")]
    rapid: Option<PathBuf>,
    /// Leave targets the correction cannot meet out of the RAPID module (default: write
    /// them with the best correction found, after a comment that says they were not met).
    #[arg(long)]
    skip_unmet: bool,
    /// Also match the flange orientation the nominal model means (default: only the tool
    /// point is put in place, with the smallest joint change; a cable calibration never
    /// measures orientation, so matching its model's orientation can move joints by
    /// degrees for nothing it has seen).
    #[arg(long)]
    keep_orientation: bool,
    /// Replace output files that exist (default: refuse them, before any work).
    #[arg(long)]
    force: bool,
}

fn load_robot(path: Option<&PathBuf>) -> Result<RobotFile> {
    match path {
        Some(p) => Ok(RobotFile::load(p)?),
        None => Ok(RobotFile::parse(IRB120_NOMINAL, "built-in irb120.toml")?),
    }
}

/// Every target of every file, checked against the joint limits; names must be unique.
fn read_targets(files: &[PathBuf], robot: &RobotFile) -> Result<Vec<Target>> {
    let joints = robot.joints.len();
    let mut all: Vec<Target> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for f in files {
        let name = f.display().to_string();
        let bytes = std::fs::read(f).map_err(|e| Error::read(f, e))?;
        let text = decode_text(bytes);
        let read = if targets::is_rapid(&name) {
            targets::rapid_targets(&text, &name, joints)
        } else {
            targets::csv_targets(&text, &name, joints)
        }?;
        for t in read {
            for (k, (v, j)) in t.joints_deg.iter().zip(&robot.joints).enumerate() {
                if *v < j.min_deg || *v > j.max_deg {
                    return Err(bad(format!(
                        "{name}: target {}: joint {} = {v} deg is outside its limits [{}, {}]",
                        t.name,
                        k + 1,
                        j.min_deg,
                        j.max_deg
                    )));
                }
            }
            if !seen.insert(t.name.to_ascii_uppercase()) {
                return Err(bad(format!(
                    "{name}: target {} is named twice (RAPID does not tell upper from lower case)",
                    t.name
                )));
            }
            all.push(t);
        }
    }
    Ok(all)
}

/// The summary and warnings on standard error.
fn tell(targets: &[Target], results: &[Compensated], summary: &CompensationSummary) {
    tell!(
        "calibrate compensate: {} targets; position correction median {:.3} mm, largest {:.3} mm; largest miss left {:.2e} mm; flange orientation off the nominal by up to {:.3} deg",
        summary.targets,
        summary.correction_median_mm,
        summary.correction_max_mm,
        summary.residual_max_mm.unwrap_or(f64::NAN),
        summary.orientation_max_deg,
    );
    for (t, r) in targets.iter().zip(results) {
        if !r.outside_limits.is_empty() {
            let joints: Vec<String> = r
                .outside_limits
                .iter()
                .map(|j| (j + 1).to_string())
                .collect();
            tell!(
                "calibrate compensate: warning: {}: the correction puts joint {} outside its limits (kept, not clipped)",
                t.name,
                joints.join(", ")
            );
        }
        if !is_met(r) {
            let why = match r.residual_mm.is_finite() {
                true => "the target is at or near a singular pose, or out of reach",
                false => "the correction failed (not a number): check --tool and the robot files",
            };
            tell!(
                "calibrate compensate: warning: {}: not met: the calibrated arm misses the intended point by {:.2e} mm: {why}",
                t.name,
                r.residual_mm
            );
        }
    }
    tell!("calibrate compensate: note: {UNSEEN}");
}

/// Refuses outputs that would overwrite an input (or, without --force, a file).
fn check_files(args: &CompensateArgs) -> Result<()> {
    let outs: Vec<(&str, &std::path::Path)> = [("--csv", &args.csv), ("--rapid", &args.rapid)]
        .iter()
        .filter_map(|(flag, p)| p.as_deref().map(|p| (*flag, p)))
        .collect();
    let mut inputs: Vec<&std::path::Path> = args.targets.iter().map(|p| p.as_path()).collect();
    inputs.push(&args.robot);
    inputs.extend(args.nominal.as_deref());
    super::outputs::check_outputs(&outs, &inputs, None, args.force)
}

/// The flange point the targets mean: `--tool`, else the calibrated file's cable point.
fn tool_point(args: &CompensateArgs, calibrated: &RobotFile) -> Result<[f64; 3]> {
    match &args.tool {
        Some(t) if t.len() != 3 || t.iter().any(|v| !v.is_finite()) => {
            Err(bad(format!("--tool {t:?}: three finite numbers in mm")))
        }
        Some(t) => Ok([t[0], t[1], t[2]]),
        None => Ok(calibrated.cable.tool_mm),
    }
}

/// Runs the subcommand.
pub(crate) fn run(args: &CompensateArgs) -> Result<()> {
    check_files(args)?;
    let calibrated = load_robot(Some(&args.robot))?;
    let (nominal, nominal_source) = match (&args.nominal, calibrated.controller_robot()) {
        (None, Some(believed)) => (believed, "recorded"),
        (None, None) => (load_robot(None)?, "built-in"),
        (Some(given), _) => (load_robot(Some(given))?, "--nominal"),
    };
    let point = tool_point(args, &calibrated)?;
    if nominal.joints.len() != calibrated.joints.len() {
        return Err(bad(format!(
            "{}: {} joints, the nominal robot has {}",
            args.robot.display(),
            calibrated.joints.len(),
            nominal.joints.len()
        )));
    }
    let targets = read_targets(&args.targets, &nominal)?;
    tell!(
        "calibrate compensate: the targets mean the point {point:?} mm of the flange ({}); give --tool X,Y,Z if the tool centre point is elsewhere",
        if args.tool.is_some() {
            "--tool"
        } else {
            "the calibrated file's cable point, the one point the calibration measured"
        }
    );
    let weight = if args.keep_orientation {
        ORIENTATION_WEIGHT_MM
    } else {
        0.0
    };
    let comp = Compensator::of_calibration(&nominal, &calibrated, Some(point), weight);
    let results = compensate_all(&comp, &targets);
    let names = targets::rapid_names(&targets);
    let setting = Setting {
        calibrated: calibrated.name.clone(),
        nominal: nominal.name.clone(),
        nominal_source: nominal_source.to_string(),
        tool_mm: point,
        tool_source: if args.tool.is_some() {
            "--tool"
        } else {
            "cable point"
        }
        .to_string(),
        keep_orientation: args.keep_orientation,
    };
    let report = compensation_report(setting, &targets, &results, &names);
    tell(&targets, &results, &report.summary);
    warn_renamed(&targets, &names, args.rapid.is_some());
    write_corrections(args, &report, &targets, &results, &names)?;
    if let Some(path) = &args.rapid {
        let robots = (&calibrated, &nominal);
        let module = (targets.as_slice(), results.as_slice(), names.as_slice());
        write_rapid(path, robots, module, args.skip_unmet)?;
    }
    Ok(())
}

/// Every target's correction.
fn compensate_all(comp: &Compensator, targets: &[Target]) -> Vec<Compensated> {
    let radians = |t: &Target| {
        t.joints_deg
            .iter()
            .map(|v| v.to_radians())
            .collect::<Vec<_>>()
    };
    targets
        .iter()
        .map(|t| comp.compensate(&radians(t)))
        .collect()
}

/// Says how many target names the RAPID module cannot take as they are.
fn warn_renamed(targets: &[Target], names: &[RapidName], rapid: bool) {
    let renamed = targets
        .iter()
        .zip(names)
        .filter(|(t, id)| t.name != id.as_str())
        .count();
    if renamed > 0 && rapid {
        tell!(
            "calibrate compensate: warning: {renamed} target name(s) are not RAPID names (a letter, then letters, digits and _, at most 32, unique without regard to case) and are written as the CSV's rapid_name column says"
        );
    }
}

/// The CSV (to `--csv`, else standard output unless `--json`) and the JSON document.
fn write_corrections(
    args: &CompensateArgs,
    report: &CompensationReport,
    targets: &[Target],
    results: &[Compensated],
    names: &[RapidName],
) -> Result<()> {
    let csv = targets::corrections_csv(targets, results, names);
    match &args.csv {
        Some(path) => write_text(path, &csv)?,
        None if args.json => {}
        None => say_raw!("{csv}"),
    }
    if args.json {
        say!("{}", serde_json::to_string_pretty(report)?);
    }
    Ok(())
}

/// The corrected targets as the RAPID module `path` (named for its file), for the
/// `(calibrated, nominal)` robots: the `(targets, their results, their RAPID names)`.
fn write_rapid(
    path: &std::path::Path,
    (calibrated, nominal): (&RobotFile, &RobotFile),
    (targets, results, names): (&[Target], &[Compensated], &[RapidName]),
    skip_unmet: bool,
) -> Result<()> {
    let module = path
        .file_stem()
        .map(|s| RapidName::sanitised(&s.to_string_lossy()))
        .unwrap_or_else(|| RapidName::sanitised("Compensated"));
    let header = [
        format!(
            "Targets corrected by calibrate {} for {} (nominal: {})",
            env!("CARGO_PKG_VERSION"),
            calibrated.name,
            nominal.name
        ),
        format!("Note: {UNSEEN}."),
    ];
    let unmet = match skip_unmet {
        true => Unmet::Skip,
        false => Unmet::Mark,
    };
    let text = targets::corrected_module(&module, &header, targets, results, names, unmet)
        .map_err(|e| Error::Unfit {
            path: path.display().to_string(),
            source: e.into(),
        })?;
    write_text(path, &text)
}

//! `calibrate`: identify a robot's kinematic parameters from logged joint angles and cable
//! lengths, compare methods on held-out points, and write the calibrated robot.

use cablecal_core::calib::method::Method;
use cablecal_core::calib::model_selection::Terms;
use cablecal_core::calib::params::{Group, Measurement, ModelKind, TrackerSigma};
use cablecal_core::calib::pipeline::Calibration;
use cablecal_core::calib::pipeline::{
    PositionModel, PriorChoice, Progress, Settings, calibrate_with_progress,
};
use cablecal_core::calib::solve::space::Coordinates;
use cablecal_core::calib::split::Split;
use cablecal_core::calib::synth::{CellSpec, synthetic_cell, to_csv, true_arm};
use cablecal_core::calib::truth::Truth;
use cablecal_core::input::tracker_csv::Mapping;
use cablecal_core::input::{
    BagTopics, CsvFormat, Dataset, HowToRead, Loaded, fingerprint, load_inputs_as,
};
use cablecal_core::report;
use cablecal_export::{urdf, urdf_template};
use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

#[macro_use]
extern crate cablecal;
use cablecal::{cli, console, files};

mod compensate;
mod error;
mod outputs;
mod values;

use error::{Error, Result, bad};

/// What `calibrate` does besides calibrating.
#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Corrected joint targets: for each target (CSV or RAPID jointtargets), the joints at
    /// which the calibrated robot puts the tool point where the nominal model (the
    /// controller's) puts it at the original target; as CSV and a RAPID module.
    Compensate(compensate::CompensateArgs),
    #[command(flatten)]
    Generate(cli::Generate),
}

/// Examples and exit codes, after the options in `--help`.
const AFTER_HELP: &str = "\
Examples:
  calibrate fixtures/robotcali/RobotCali_Sheet1_120pts.csv --split blocks
      calibrate the paper's data, judged on held-out pose groups
  calibrate cell.mcap --validate cell2.mcap --output calibrated.toml
      calibrate a daemon log, check it on a second recording, write the robot file
  calibrate --synthetic 2000 --method all --json
      all twelve methods on simulated points of the built-in cell, as JSON
  calibrate compensate --robot calibrated.toml Cell.mod --rapid CellCompensated.mod
      corrected jointtargets of a RAPID module for the calibrated robot

Exit codes:
  0  done
  1  a failure (an unwritable output, an internal error)
  2  bad input or usage (the message names the file, line, column or flag)";

/// `--method`'s values: the method names and `all`, listed in `--help` and offered to
/// shell completion; anything else is refused naming the known ones.
#[derive(Debug, Clone, Copy)]
struct MethodName;

impl clap::builder::TypedValueParser for MethodName {
    type Value = String;

    fn parse_ref(
        &self,
        _cmd: &clap::Command,
        _arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> std::result::Result<String, clap::Error> {
        let text = value.to_string_lossy();
        Method::parse_list(&text)
            .map(|_| text.into_owned())
            .map_err(|e| {
                clap::Error::raw(clap::error::ErrorKind::InvalidValue, format!("{}\n", e.0))
            })
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        let names = Method::ALL.iter().map(|m| m.name()).chain(["all"]);
        Some(Box::new(names.map(clap::builder::PossibleValue::new)))
    }
}

/// Highest harmonic order `--model ...+harmonic:N` accepts.
const MAX_HARMONIC_ORDER: u8 = 64;

/// `--split`: `random`, `sequential`, `blocks`, `none`, `kfold:K`, `groups:K` or `runs:K`.
fn parse_split_arg(s: &str) -> std::result::Result<Split, String> {
    Split::parse(s).map_err(|e| e.0)
}

/// Search coordinates of the derivative-free methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum CoordinatesArg {
    Whitened,
    Raw,
}

/// `--position-model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PositionArg {
    Auto,
    Kinematic,
    Xyz,
}

/// Calibrate a robot from joint angles and drawstring cable lengths.
#[derive(Debug, Parser)]
#[command(
    name = "calibrate",
    version,
    about = "Calibrate a robot's kinematics from joint angles and drawstring cable lengths",
    after_help = AFTER_HELP,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// Input files: RobotCali CSV (x,y,z,q1..qN,L[,session]; degrees and mm), MCAP logs of
    /// `acquire` (also cut-off .mcap.active files; sessions are matched by their ids) or
    /// ROS 2 bags in MCAP (points found in the joint and length streams by the window logic).
    #[arg(required_unless_present = "synthetic")]
    inputs: Vec<String>,
    /// Methods (the paper's M1-M12), comma-separated, or all.
    #[arg(long, default_value = "lm", value_delimiter = ',', value_parser = MethodName, help_heading = "Methods")]
    method: Vec<String>,
    /// random, sequential, kfold:K, blocks (leave one pose group out), groups:K (K folds of
    /// whole pose groups), runs:K (K folds of consecutive pose groups: parts of the
    /// workspace recorded apart), regions:K (K workspace regions), sessions (leave one
    /// recording out) or none.
    ///
    /// Default: random, or none with --validate.
    #[arg(long, value_parser = parse_split_arg, value_name = "SPLIT", help_heading = "Validation")]
    split: Option<Split>,
    /// Fraction of points used for training (random and sequential splits).
    #[arg(long, default_value_t = 0.8, help_heading = "Validation")]
    train_fraction: f64,
    /// Seed of the split and of the stochastic methods.
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Number of seeded random splits (seeds seed, seed+1, ...), 1 to 1000.
    #[arg(long, default_value_t = 1, help_heading = "Validation")]
    repeats: usize,
    /// Parameter groups held at their nominal or configured values.
    #[arg(long, value_delimiter = ',', value_parser = values::fixed_group(), help_heading = "Model")]
    fix: Vec<Group>,
    /// Nominal robot file (TOML); default: the built-in ABB IRB 120 of the paper's Table I.
    #[arg(long, help_heading = "Model")]
    robot: Option<PathBuf>,
    /// Kinematic model: dh (standard DH) or hayati (extra beta on parallel axes), with
    /// optional parts +compliance (joint deflection under gravity) and +harmonic
    /// (first-harmonic joint errors) or +harmonic:N (harmonics 1..N, N up to 64), e.g.
    /// dh+compliance or hayati+compliance+harmonic:8.
    ///
    /// Default: dh, with the parts the model selection chooses.
    #[arg(long, value_parser = parse_model, help_heading = "Model")]
    model: Option<(ModelKind, Terms)>,
    /// LM prior toward the nominal DH and tool: "auto" (chosen by cross-validation over
    /// pose groups of the training points), "SIGMA_MM,SIGMA_DEG" or "none".
    #[arg(
        long,
        default_value = "auto",
        value_parser = values::prior,
        value_name = "auto|SIGMA_MM,SIGMA_DEG|none",
        help_heading = "Model"
    )]
    prior: PriorChoice,
    /// A separate recording to validate the calibration on: the robot is held, and only
    /// what the recording does not share with the inputs is refitted there (a cable
    /// anchor and zeros, a tracker placement's transform); a file whose session column
    /// names a session of the inputs keeps its trained setup.
    #[arg(long, num_args = 1.., value_name = "FILE", help_heading = "Validation")]
    validate: Vec<String>,
    /// Also identify a gain error of the cable sensor (structurally tied to the robot's
    /// overall scale: useful with --fix dh or with the prior).
    #[arg(long, help_heading = "Model")]
    cable_gain: bool,
    /// Where a cable calibration takes the attachment point's positions from: kinematic
    /// (forward kinematics of the recorded joints), xyz (the inputs' x, y, z, the
    /// controller's flange at its full-precision joints, plus the change of the flange the
    /// calibration makes), or auto: xyz when every input has x, y, z that agree with the
    /// controller's DH table (the robot file's [[controller_joint]], else its joints) as
    /// the joints' rounding predicts and that rounding costs more than their resolution.
    #[arg(long, value_enum, default_value_t = PositionArg::Auto, help_heading = "Model")]
    position_model: PositionArg,
    /// The same as --position-model xyz.
    #[arg(long, conflicts_with = "position_model", help_heading = "Model")]
    anchor_xyz: bool,
    /// EKF passes over the training points (the paper's I1).
    #[arg(long, help_heading = "Methods")]
    ekf_passes: Option<usize>,
    /// QIBAS iterations (the paper's T).
    #[arg(long, help_heading = "Methods")]
    qibas_iterations: Option<usize>,
    /// BAS iterations.
    #[arg(long, help_heading = "Methods")]
    bas_iterations: Option<usize>,
    /// Search coordinates of BAS/QIBAS.
    #[arg(long, value_enum, default_value = "whitened", help_heading = "Methods")]
    coordinates: CoordinatesArg,
    /// Print one JSON object on standard output instead of tables.
    #[arg(long, help_heading = "Output")]
    json: bool,
    /// Write the calibrated robot (first method, first fold) as a robot TOML file.
    #[arg(long, help_heading = "Output")]
    output: Option<PathBuf>,
    /// Write the calibrated robot (the one --output writes) as URDF: one revolute joint per
    /// DH row, metres and radians, the cable point and anchor as fixed frames.
    #[arg(long, value_name = "FILE", help_heading = "Output")]
    output_urdf: Option<PathBuf>,
    /// Write --output-urdf into this URDF of the same robot instead (a support package's,
    /// with meshes): the arm's joint origins are replaced by the calibrated ones, the rest
    /// is kept; refused when the file does not move as the nominal robot does.
    #[arg(
        long,
        value_name = "FILE",
        requires = "output_urdf",
        help_heading = "Output"
    )]
    urdf_template: Option<PathBuf>,
    /// Write the nominal robot (--robot, or the built-in IRB 120) as URDF.
    #[arg(long, value_name = "FILE", help_heading = "Output")]
    nominal_urdf: Option<PathBuf>,
    /// Write every point of every fold as CSV: fold, point, session, group, role
    /// (train/test), joints (deg), measured length, and the residual (model minus
    /// measurement, mm) before and after each method.
    #[arg(long, value_name = "FILE", help_heading = "Output")]
    export_points: Option<PathBuf>,
    /// Write SVG plots into this directory.
    #[arg(long, help_heading = "Output")]
    report: Option<PathBuf>,
    /// Replace output files that exist, and a --report directory's plots (default: refuse
    /// them, before any work).
    #[arg(long, help_heading = "Output")]
    force: bool,
    /// Instead of inputs, simulate N points of the built-in cell (true robot: Table IV; with
    /// --robot FILE, that robot with every DH length and angle moved by a seeded error of
    /// 0.5 mm / 0.05 deg).
    #[arg(long, value_name = "N", help_heading = "Synthetic data")]
    synthetic: Option<usize>,
    /// Cable noise of --synthetic, mm (standard deviation).
    #[arg(long, default_value_t = 0.01, help_heading = "Synthetic data")]
    noise_mm: f64,
    /// Joint-angle noise of --synthetic, degrees (standard deviation).
    #[arg(long, default_value_t = 0.001, help_heading = "Synthetic data")]
    joint_noise_deg: f64,
    /// CSV delimiter: "," or ";" (default: found from the header line).
    #[arg(long, value_parser = [",", ";"], hide_possible_values = true, help_heading = "Input")]
    delimiter: Option<String>,
    /// CSV numbers use a decimal comma (12,5); the default with a ";" delimiter.
    #[arg(long, help_heading = "Input")]
    decimal_comma: bool,
    /// With MCAP logs: re-derive the points from the raw EGM and indicator streams with
    /// the daemon's settle and window logic, instead of reading the stored points.
    #[arg(long, help_heading = "Input")]
    rederive: bool,
    /// Calibrate from the first N points of the inputs only, in recording order: what a
    /// shorter run of the same plan would have given (1 or more).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..), help_heading = "Input")]
    first_points: Option<u64>,
    /// With ROS 2 bags (MCAP, CDR): the sensor_msgs/msg/JointState topic.
    #[arg(long, default_value = "/joint_states", help_heading = "Input")]
    joint_topic: String,
    /// With ROS 2 bags: the std_msgs/msg/Float64 topic of the cable length, metres.
    #[arg(long, default_value = "/cable_length", help_heading = "Input")]
    length_topic: String,
    /// Also save the --synthetic points as CSV.
    #[arg(long, help_heading = "Synthetic data")]
    write_data: Option<PathBuf>,
    /// What the inputs measure: cable (drawstring lengths), or a kind read through
    /// --mapping (a tracker's point or pose, a ball-bar's distance; docs/calibrate.md).
    ///
    /// Default: the kind of what --mapping reads, else cable.
    #[arg(long, value_parser = values::measurement(), help_heading = "Model")]
    measurement: Option<Measurement>,
    /// A TOML column mapping for tracker exports (CSV): which columns are the joints, the
    /// position, the orientation, their units and conventions (see config/mappings/).
    #[arg(long, value_name = "FILE", help_heading = "Input")]
    mapping: Option<PathBuf>,
    /// Tracker rows without deviations of their own weigh as readings of this standard
    /// deviation: position mm, orientation degrees.
    #[arg(long, value_name = "MM,DEG", value_parser = values::sigma, help_heading = "Model")]
    sigma: Option<TrackerSigma>,
    /// Orientation noise of a --synthetic pose measurement, degrees (standard deviation
    /// per axis; --noise-mm is then the position noise per axis).
    #[arg(long, default_value_t = 0.001, help_heading = "Synthetic data")]
    noise_deg: f64,
    #[command(flatten)]
    verbosity: cli::Verbosity,
}

/// The mapping file of `--mapping`, if given.
fn mapping_of(args: &Args) -> Result<Option<Mapping>> {
    let Some(path) = &args.mapping else {
        return Ok(None);
    };
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
    Ok(Some(Mapping::parse(&text, &origin)?))
}

/// `--measurement`, or what the mapping implies.
fn measurement_of(args: &Args, mapping: Option<&Mapping>) -> Result<Measurement> {
    let mapped = mapping.map(Mapping::reading);
    let inferred = Measurement::implied(mapped)
        .ok_or_else(|| bad("the mapping's readings are of no measurement kind"))?;
    let Some(m) = args.measurement else {
        return Ok(inferred);
    };
    let text = m.name();
    if args.inputs.is_empty() {
        return Ok(m);
    }
    match mapped {
        None if m.mapped() => Err(bad(format!(
            "--measurement {text} needs --mapping FILE naming the input's columns"
        ))),
        Some(_) if !m.mapped() => Err(bad(format!(
            "--mapping names the columns of a mapped input: --measurement {text} reads none (use {})",
            inferred.name()
        ))),
        Some(r) if !r.feeds(m.reading()) => Err(bad(format!(
            "--measurement {text} needs a mapping that reads {}",
            m.description()
        ))),
        _ => Ok(m),
    }
}

fn settings(args: &Args, mapping: Option<&Mapping>) -> Result<Settings> {
    let split = match (&args.split, args.validate.is_empty()) {
        (Some(s), _) => *s,
        (None, true) => Split::Random,
        (None, false) => Split::None,
    };
    let mut s = Settings {
        methods: Method::parse_list(&args.method.join(",")).map_err(|e| bad(e.0))?,
        split,
        train_fraction: args.train_fraction,
        seed: args.seed,
        repeats: args.repeats,
        position: match (args.anchor_xyz, args.position_model) {
            (true, _) | (_, PositionArg::Xyz) => PositionModel::Xyz,
            (false, PositionArg::Kinematic) => PositionModel::Kinematic,
            (false, PositionArg::Auto) => PositionModel::Auto,
        },
        ..Settings::default()
    };
    check_split(args, s.split)?;
    if let Some((base, terms)) = args.model {
        s.model = base;
        s.terms = Some(terms);
    }
    s.method.coordinates = match args.coordinates {
        CoordinatesArg::Whitened => Coordinates::Whitened,
        CoordinatesArg::Raw => Coordinates::Raw,
    };
    s.fixed.extend(&args.fix);
    s.cable_gain = args.cable_gain;
    s.prior = args.prior;
    s.measurement = measurement_of(args, mapping)?;
    if let Some(sigma) = args.sigma {
        s.sigma = sigma;
    }
    if let Some(p) = args.ekf_passes {
        s.method.ekf.passes = p;
    }
    if let Some(t) = args.qibas_iterations {
        s.method.qibas.iterations = t;
    }
    if let Some(t) = args.bas_iterations {
        s.method.bas.iterations = t;
    }
    Ok(s)
}

/// Refuses a training fraction outside (0, 1) for a split that uses it, and a number of
/// repeats outside 1..=MAX_REPEATS.
fn check_split(args: &Args, split: Split) -> Result<()> {
    if !(args.train_fraction > 0.0 && args.train_fraction < 1.0) && split != Split::None {
        return Err(bad(format!(
            "--train-fraction {} must be in (0, 1)",
            args.train_fraction
        )));
    }
    if !(1..=MAX_REPEATS).contains(&args.repeats) {
        return Err(bad(format!(
            "--repeats {}: 1 to {MAX_REPEATS}",
            args.repeats
        )));
    }
    Ok(())
}

/// `--model`'s value parser: `dh` or `hayati`, with optional `+compliance` and
/// `+harmonic[:N]` in any order.
fn parse_model(text: &str) -> std::result::Result<(ModelKind, Terms), String> {
    let mut parts = text.split('+').map(str::trim);
    let base = match parts.next() {
        Some("dh") => ModelKind::Dh,
        Some("hayati") => ModelKind::Hayati,
        _ => {
            return Err(format!(
                "unknown model {text:?} (dh or hayati, with +compliance, +harmonic or +harmonic:N)"
            ));
        }
    };
    let mut terms = Terms::default();
    for p in parts {
        match p.split_once(':') {
            None if p == "compliance" => terms.compliance = true,
            None if p == "harmonic" => terms.harmonic = 1,
            Some(("harmonic", n)) => terms.harmonic = harmonic_order(n)?,
            _ => {
                return Err(format!(
                    "{text:?}: unknown part {p:?} (compliance, harmonic or harmonic:N)"
                ));
            }
        }
    }
    Ok((base, terms))
}

/// The N of `+harmonic:N`: 1 to [`MAX_HARMONIC_ORDER`].
fn harmonic_order(n: &str) -> std::result::Result<u8, String> {
    match n.trim().parse::<u8>() {
        Ok(k) if (1..=MAX_HARMONIC_ORDER).contains(&k) => Ok(k),
        _ => Err(format!(
            "+harmonic:{n}: the order must be a whole number from 1 to {MAX_HARMONIC_ORDER}"
        )),
    }
}

/// The robot's joint limits, degrees.
/// How the CSV inputs are written, from `--delimiter` and `--decimal-comma`.
fn csv_format(args: &Args) -> CsvFormat {
    CsvFormat {
        delimiter: args.delimiter.as_deref().map(|d| d.as_bytes()[0]),
        decimal_comma: args.decimal_comma.then_some(true),
    }
}

fn limits_of(robot: &RobotFile) -> Vec<(f64, f64)> {
    robot
        .joints
        .iter()
        .map(|j| (j.min_deg, j.max_deg))
        .collect()
}

/// What the calibration reads: its points, the names of its inputs and, for a simulated
/// cell or `--synthetic`, the hidden truth its result is measured against (never fitted).
struct Inputs {
    data: Dataset,
    names: Vec<String>,
    truth: Option<Truth>,
}

fn load(args: &Args, robot: &mut RobotFile, mapping: Option<&Mapping>) -> Result<Inputs> {
    if let Some(n) = args.synthetic {
        if !args.inputs.is_empty() {
            return Err(bad("give either inputs or --synthetic, not both"));
        }
        let truth = true_arm(robot, args.robot.is_none(), args.seed)?;
        let cell = CellSpec {
            points: n,
            measurement: measurement_of(args, None)?,
            noise_mm: args.noise_mm,
            noise_deg: args.noise_deg,
            joint_noise_deg: args.joint_noise_deg,
            seed: args.seed,
        };
        let (data, truth) = synthetic_cell(truth, robot, &cell);
        if let Some(path) = &args.write_data {
            write_text(path, &to_csv(&data))?;
        }
        return Ok(Inputs {
            data,
            names: vec![format!("synthetic:{n}")],
            truth,
        });
    }
    let loaded = read_inputs(args, &args.inputs, robot, mapping, "file")?;
    // A log carries the cell's guess of the cable attachment point; a robot file without
    // one takes it as the starting value.
    if let Some(tool) = loaded.tool_mm
        && robot.cable.tool_mm == [0.0; 3]
    {
        robot.cable.tool_mm = tool;
    }
    let mut data = loaded.data;
    if let Some(n) = args.first_points {
        data.points
            .truncate(usize::try_from(n).unwrap_or(usize::MAX));
    }
    let truth = loaded.sim_truth.and_then(|t| {
        Truth::of_record(&t)
            .inspect_err(|e| warn_once(&format!("the simulated truth is not used: {e}")))
            .ok()
    });
    Ok(Inputs {
        data,
        names: args.inputs.clone(),
        truth,
    })
}

/// Reads `paths` as the flags say (CSV format, re-derivation), telling the notes (a cut-off
/// log, repeated inputs) as warnings. A CSV file without a session column is a session
/// labelled `label_prefix` and its place in `paths`.
fn read_inputs(
    args: &Args,
    paths: &[String],
    robot: &RobotFile,
    mapping: Option<&Mapping>,
    label_prefix: &str,
) -> Result<Loaded> {
    let topics = BagTopics {
        joint: args.joint_topic.clone(),
        length: args.length_topic.clone(),
        joint_names: robot.joint_names(),
    };
    let how = HowToRead {
        rederive: args.rederive,
        format: csv_format(args),
        topics: &topics,
        mapping,
        label_prefix,
    };
    let mut loaded = load_inputs_as(paths, &limits_of(robot), &how)?;
    for n in std::mem::take(&mut loaded.notes) {
        warn_once(&n);
    }
    for (path, toml) in &loaded.recorded_robots {
        if let Some(w) = recorded_robot_mismatch(args, robot, path, toml) {
            warn_once(&w);
        }
    }
    Ok(loaded)
}

/// A warning if the robot the log at `path` was recorded with (its robot file `toml`) is
/// another model than the one calibrated: its joint readings are that robot's, so a fit
/// with another's geometry is meaningless however small its residuals.
fn recorded_robot_mismatch(
    args: &Args,
    robot: &RobotFile,
    path: &str,
    toml: &str,
) -> Option<String> {
    let recorded = RobotFile::parse(toml, path).ok()?;
    let differences = recorded.geometry_differences(robot);
    if differences.is_empty() {
        return None;
    }
    let given = args
        .robot
        .as_ref()
        .map_or("the built-in IRB 120".to_string(), |p| {
            format!("--robot {}", p.display())
        });
    Some(format!(
        "{path} was recorded with the robot \"{}\", and {given} (\"{}\") is another model: {}; calibrate with the robot file the log was recorded with",
        recorded.name,
        robot.name,
        differences.join(", ")
    ))
}

/// The separate recording of `--validate`, if given.
fn load_validation(
    args: &Args,
    robot: &RobotFile,
    mapping: Option<&Mapping>,
) -> Result<Option<Dataset>> {
    if args.validate.is_empty() {
        return Ok(None);
    }
    let inputs: Vec<_> = args.inputs.iter().map(|t| (t, fingerprint(t))).collect();
    for v in &args.validate {
        let print = fingerprint(v);
        if let Some((t, _)) = inputs.iter().find(|(_, p)| print.is_some() && *p == print) {
            warn_once(&format!(
                "--validate {v} holds the same bytes as the input {t}: its figure is the training fit, not a validation"
            ));
        }
    }
    // Its own labels: a file without a session column is a new session (a new cable
    // zero, a new tracker placement), one with a session the inputs had shares it.
    Ok(Some(
        read_inputs(args, &args.validate, robot, mapping, "validation")?.data,
    ))
}

/// The terminal report: identifiability, selection, metrics, timings and parameters.
fn print_tables(cal: &Calibration, summary: &report::Summary) {
    let first = &cal.folds[0];
    say_raw!("{}", report::position_text(cal));
    say_raw!(
        "{}",
        report::identifiability_text(&cal.structural, &first.data, &cal.layout, &first.free)
    );
    say_raw!("{}", report::selection_text(first, cal.layout.model()));
    say_raw!("{}", report::metrics_table(summary, cal.folds.len()));
    say_raw!("{}", report::orientation_table(summary, cal.folds.len()));
    say_raw!("{}", report::pooled_text(summary, cal.folds.len()));
    say_raw!("{}", report::validation_text(first));
    say_raw!("{}", report::timing_table(summary));
    for run in &first.runs {
        let title = format!("Calibrated parameters, {} (first fold)", run.method.name());
        say_raw!("{}", report::dh_table(&cal.layout, &run.x, &title));
        say_raw!(
            "{}",
            report::uncertainty_table(&cal.layout, &cal.nominal, run)
        );
    }
    say_raw!("{}", report::headline_text(first, cal.layout.measurement()));
}

/// The calibrated robot of the first method and fold, named after it.
fn calibrated_robot(cal: &Calibration, robot: &RobotFile) -> Result<RobotFile> {
    let run = &cal.folds[0].runs[0];
    if !run.method.is_kinematic() {
        return Err(bad(format!(
            "--output and --output-urdf need a kinematic method first in --method; {} learns an error model, not a robot",
            run.method.name()
        )));
    }
    let name = format!("{} calibrated by {}", robot.name, run.method.name());
    Ok(cal.layout.robot_file(&run.x, robot, &name))
}

/// `--output`: the calibrated robot file of the first method, with its sigmas as comments.
fn write_robot_file(
    path: &std::path::Path,
    cal: &Calibration,
    robot: &RobotFile,
    inputs: &[String],
) -> Result<()> {
    let file = calibrated_robot(cal, robot)?;
    let run = &cal.folds[0].runs[0];
    let mut comment = format!(
        "Calibrated robot written by calibrate {} from {}\nmethod {}, model {}, {} points",
        env!("CARGO_PKG_VERSION"),
        inputs.join(", "),
        run.method.name(),
        cal.folds[0].candidate.describe(cal.layout.model()),
        cal.folds[0].train.len()
    );
    if let Some(u) = &run.uncertainty {
        comment.push_str("\nStandard deviations (1 sigma) of the identified parameters:");
        for (&j, &sd) in u.free.iter().zip(&u.sigma) {
            comment.push_str(&format!(
                "\n  {} = {:.6} +- {:.6} {}",
                cal.layout.params()[j].name,
                cal.layout.display_value(j, &run.x),
                sd * cal.layout.display_scale(j),
                cal.layout.unit(j)
            ));
        }
    }
    write_text(path, &file.to_toml(&comment))
}

/// Writes an output document: to standard output when `path` is `-`, else to the file,
/// which is then listed in the closing summary.
fn write_text(path: &std::path::Path, text: &str) -> Result<()> {
    if path == std::path::Path::new("-") {
        say_raw!("{text}");
        return Ok(());
    }
    write_bytes(path, text.as_bytes())
}

/// Writes `bytes` to the file `path` atomically and remembers it for the closing summary.
fn write_bytes(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    outputs::write_atomically(path, bytes)?;
    WRITTEN
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(path.display().to_string());
    Ok(())
}

/// `--report DIR`: the SVG plots and the Foxglove scene, each written as every output is.
fn write_report(
    cal: &Calibration,
    data: &Dataset,
    robot: &RobotFile,
    dir: &std::path::Path,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, "create", e))?;
    let plots = report::render_report(cal, data).map_err(|e| Error::report("--report", e))?;
    for (name, svg) in plots {
        write_text(&dir.join(name), &svg)?;
    }
    let scene = report::render_scene(cal, data, robot).map_err(|e| Error::report("--report", e))?;
    write_bytes(&dir.join("scene.mcap"), &scene)
}

/// The files this run wrote, for the closing summary.
static WRITTEN: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// The warnings told so far: each is told once.
static WARNED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Tells `text` as a warning on standard error unless it was told before (or `-q`).
fn warn_once(text: &str) {
    let mut told = WARNED.lock().unwrap_or_else(|e| e.into_inner());
    if !told.iter().any(|t| t == text) {
        tell!("calibrate: warning: {text}");
        told.push(text.to_string());
    }
}

/// Every output file given, with its flag.
fn output_files(args: &Args) -> Vec<(&'static str, &std::path::Path)> {
    [
        ("--output", &args.output),
        ("--output-urdf", &args.output_urdf),
        ("--nominal-urdf", &args.nominal_urdf),
        ("--export-points", &args.export_points),
        ("--write-data", &args.write_data),
    ]
    .into_iter()
    .filter_map(|(flag, p)| p.as_deref().map(|p| (flag, p)))
    .collect()
}

/// The output flag given as `-` (standard output), if any; at most one may be, and not
/// with --json, whose document standard output already carries.
fn stdout_output(args: &Args) -> Result<Option<&'static str>> {
    let given: Vec<&str> = output_files(args)
        .into_iter()
        .filter(|(_, p)| *p == std::path::Path::new("-"))
        .map(|(flag, _)| flag)
        .collect();
    match given.as_slice() {
        [] => Ok(None),
        [one] if !args.json => Ok(Some(one)),
        [one] => Err(bad(format!(
            "{one} -: standard output carries the --json document; give {one} a file name"
        ))),
        _ => Err(bad(format!(
            "{}: only one output can go to standard output (-)",
            given.join(", ")
        ))),
    }
}

/// The URDF outputs: the calibrated robot and the nominal one, as asked.
fn write_urdfs(args: &Args, cal: &Calibration, robot: &RobotFile) -> Result<()> {
    if let Some(path) = &args.output_urdf {
        let calibrated = calibrated_robot(cal, robot)?;
        let text = match &args.urdf_template {
            Some(template) => into_template(template, robot, &calibrated)?,
            None => urdf::urdf(&calibrated, &urdf::robot_name(&calibrated.name)),
        };
        write_text(path, &text)?;
    }
    if let Some(path) = &args.nominal_urdf {
        write_text(path, &urdf::urdf(robot, &urdf::robot_name(&robot.name)))?;
    }
    Ok(())
}

/// The calibration written into the `--urdf-template` file.
fn into_template(
    template: &std::path::Path,
    nominal: &RobotFile,
    calibrated: &RobotFile,
) -> Result<String> {
    let name = template.display();
    let text = std::fs::read_to_string(template).map_err(|e| Error::read(template, e))?;
    urdf_template::calibrated_template(&text, nominal, calibrated).map_err(|e| Error::Unfit {
        path: name.to_string(),
        source: e.into(),
    })
}

/// A bar on standard error for runs of several steps (methods times folds), on a
/// terminal and without `-q`; hidden otherwise.
struct StepBar(indicatif::ProgressBar);

impl StepBar {
    fn new() -> StepBar {
        let shown = std::io::IsTerminal::is_terminal(&std::io::stderr()) && !console::quiet();
        let style = indicatif::ProgressStyle::with_template(
            "calibrating [{bar:30}] {pos}/{len} fits, about {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("#>-");
        let bar = match shown {
            true => indicatif::ProgressBar::new(0).with_style(style),
            false => indicatif::ProgressBar::hidden(),
        };
        StepBar(bar)
    }
}

impl Progress for StepBar {
    fn steps(&self, total: usize) {
        if total < 2 {
            self.0
                .set_draw_target(indicatif::ProgressDrawTarget::hidden());
        }
        self.0.set_length(total as u64);
    }

    fn step_done(&self) {
        self.0.inc(1);
    }
}

/// Checks, before any work, that no output file is one of the run's input files, and that
/// each can be written ([`outputs::check_outputs`]).
fn check_outputs(args: &Args) -> Result<()> {
    let outs = output_files(args);
    let mut inputs: Vec<&std::path::Path> = args
        .inputs
        .iter()
        .chain(&args.validate)
        .map(std::path::Path::new)
        .collect();
    inputs.extend(args.robot.as_deref());
    inputs.extend(args.mapping.as_deref());
    inputs.extend(args.urdf_template.as_deref());
    outputs::check_outputs(&outs, &inputs, args.report.as_deref(), args.force)
}

/// The most random splits one run may make: each is a whole calibration, and a thousand
/// already give its spread to about 2%.
const MAX_REPEATS: usize = 1000;

fn run(args: &Args) -> Result<()> {
    let piped = stdout_output(args)?;
    check_outputs(args)?;
    let mapping = mapping_of(args)?;
    let settings = settings(args, mapping.as_ref())?;
    let mut robot = match &args.robot {
        Some(p) => RobotFile::load(p)?,
        None => RobotFile::parse(IRB120_NOMINAL, "built-in irb120.toml")?,
    };
    let Inputs {
        data,
        names: inputs,
        truth,
    } = load(args, &mut robot, mapping.as_ref())?;
    let validation = load_validation(args, &robot, mapping.as_ref())?;
    let bar = StepBar::new();
    let cal = calibrate_with_progress(&robot, &data, validation.as_ref(), &settings, &bar)?;
    bar.0.finish_and_clear();
    let summary = report::summarise(&cal);
    if args.verbosity.verbose > 0 {
        for line in report::fold_lines(&cal) {
            tell!("{line}");
        }
    }
    for w in report::warnings(&cal) {
        warn_once(&w);
    }
    if args.json {
        let mut doc = report::report(&cal, &inputs, &settings.split.name());
        if let Some(t) = &truth {
            doc = report::with_truth(doc, &cal, &robot, t);
        }
        say!("{}", serde_json::to_string_pretty(&doc)?);
    } else if piped.is_none() {
        print_tables(&cal, &summary);
        if let Some(t) = &truth {
            say_raw!("{}", report::truth_text(&cal, &robot, t));
        }
    }
    if let Some(path) = &args.output {
        write_robot_file(path, &cal, &robot, &inputs)?;
    }
    write_urdfs(args, &cal, &robot)?;
    if let Some(path) = &args.export_points {
        let text =
            report::points_csv(&cal, &data).map_err(|e| Error::report("--export-points", e))?;
        write_text(path, &text)?;
    }
    if let Some(dir) = &args.report {
        write_report(&cal, &data, &robot, dir)?;
    }
    let written = WRITTEN.lock().unwrap_or_else(|e| e.into_inner());
    let warned = WARNED.lock().map_or(0, |w| w.len());
    tell!("{}", report::closing_line(&cal, &summary, &written, warned));
    Ok(())
}

fn main() -> ExitCode {
    let args: Args = cli::parse();
    console::set_quiet(args.verbosity.quiet);
    cli::init_logging(args.verbosity);
    let result = match &args.command {
        Some(Command::Compensate(c)) => compensate::run(c),
        Some(Command::Generate(what)) => {
            cli::generate(<Args as clap::CommandFactory>::command(), what)
                .map_err(|e| Error::write("the generated file".as_ref(), "write", e))
        }
        None => run(&args),
    };
    let result = result.and_then(|()| console::stdout_status().map_err(Error::Stdout));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            note!("calibrate: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

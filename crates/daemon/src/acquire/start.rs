//! `acquire --points N` / `--sim` / `--resume FILE`: turns the command line and the
//! configuration into a run (plan, session, output file, devices) and runs it. Bad input
//! and missing devices are told apart from failures, for systemd's restart policy.
//!
//! The steps: load the configuration once; plan (or resume) the run; refuse an existing
//! output; open the devices (the simulated cell's or the real ones) behind one
//! [`Devices`]; build the file head from serialisable metadata; run.

use super::config::{AcquireFile, DEFAULT_PATH, RobotConfig, SIM};
use super::observe::Console;
use super::plan;
use super::run::view::View;
use super::run::{Devices, RunError, RunSetup, RunSummary, StopRules, run};
use super::settings::{AcquireTable, PlanTable};
use super::tour::Timing;
use crate::cell::motion::JointLimits;
use crate::error::AcquireError;
use crate::live::LiveView;
use crate::sim::cell::SimCell;
use crate::sim::options::SimTable;
use crate::sim::truth::TrueRobot;
use abb_egm::EgmReceiver;
use abb_rws::client::{RwsClient, RwsOptions};
use cablecal_export::urdf;
use cablecal_log::measure::WindowOptions;
use cablecal_log::reader::read_log;
use cablecal_log::recorder::{FileHead, HeadAttachment, RecorderOptions, directory_of};
use cablecal_log::records::{SIM_TRUTH_KEY, SIM_TRUTH_METADATA, SimTruth};
use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};
use drawstring::{Indicator, IndicatorConfig};
use serde::Serialize;
use std::collections::BTreeMap;
use std::future::Future;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The run's command-line arguments.
#[derive(Debug, Clone, Default)]
pub struct RunArgs {
    pub config: Option<PathBuf>,
    pub sim: bool,
    pub points: Option<usize>,
    pub poses: Option<PathBuf>,
    pub output: Option<PathBuf>,
    pub resume: Option<PathBuf>,
    /// Resume the newest log of the same plan in the log directory if its plan is not done
    /// (what the systemd unit does, so that a restart continues instead of starting over).
    pub resume_unfinished: bool,
    pub progress: bool,
    /// Serve the live view (Foxglove WebSocket) here while the run goes on.
    pub live: Option<std::net::SocketAddr>,
    /// Stop at this predicted position sigma, mm (overrides `[plan] until_sigma_mm`).
    pub until_sigma_mm: Option<f64>,
    /// Stop after this much robot time, minutes (overrides `[plan] max_cell_minutes`).
    pub max_cell_minutes: Option<f64>,
}

/// Most points one run may plan.
pub const MAX_POINTS: usize = super::settings::MAX_PLAN_POINTS;

fn bad(e: impl std::fmt::Display) -> AcquireError {
    AcquireError::bad(e)
}

/// What the plan and session come from: a fresh plan or the log of an interrupted run.
struct Planned {
    session: String,
    /// The pose group of each pose.
    groups: Vec<usize>,
    /// Tares counted in the log directory now.
    tares: u64,
    poses: Vec<Vec<f64>>,
    first_pose: usize,
    resumed_from: Option<String>,
    /// The position sigma each prefix of a generated `i-optimal` plan predicts, mm.
    sigma_mm: Vec<f64>,
}

/// A UTC time as 20261215T061515 (for file names and session ids).
fn compact_utc(wall_ns: u64) -> String {
    hostclock::rfc3339(wall_ns)[..19]
        .chars()
        .filter(|c| c.is_ascii_digit() || *c == 'T')
        .collect()
}

fn session_id() -> String {
    let now = hostclock::Stamp::now();
    format!(
        "s{}Z-{:04x}",
        compact_utc(now.wall_ns),
        (now.mono_ns >> 10) & 0xffff
    )
}

/// The configuration, read and validated once.
struct Loaded {
    origin: String,
    text: String,
    indicator: IndicatorConfig,
    robot_cfg: RobotConfig,
    acq: AcquireTable,
    plan: PlanTable,
    sim: SimTable,
    robot: RobotFile,
    robot_toml: String,
}

/// Reads the configuration file (the built-in simulated cell's with `--sim` and no
/// `--config`) and the robot file it names.
fn load_configuration(args: &RunArgs) -> Result<Loaded, AcquireError> {
    let (file, origin, text) = match (&args.config, args.sim) {
        (None, true) => (
            AcquireFile::parse(SIM, "sim.toml (built in)").map_err(bad)?,
            "sim.toml".to_string(),
            SIM.to_string(),
        ),
        (path, _) => {
            let path = path.clone().unwrap_or_else(|| PathBuf::from(DEFAULT_PATH));
            let origin = path.display().to_string();
            let text = std::fs::read_to_string(&path)
                .map_err(|e| bad(format!("{origin}: cannot read the configuration: {e}")))?;
            let file = AcquireFile::parse(&text, &origin).map_err(bad)?;
            (file, origin, text)
        }
    };
    let indicator = file.indicator(&origin).map_err(bad)?;
    let robot_cfg = file.robot(&origin).map_err(bad)?;
    let (acq, plan, sim) = file.run_tables(&origin).map_err(bad)?;
    let (robot, robot_toml) = load_robot_file(&acq, &origin)?;
    Ok(Loaded {
        origin,
        text,
        indicator,
        robot_cfg,
        acq,
        plan,
        sim,
        robot,
        robot_toml,
    })
}

/// The axes the ABB link moves and reads: a RAPID `jointtarget`'s six robot axes and its
/// six external ones, which EGM streams as its joints and external joints. A robot file's
/// joints are the arm's axes in that order (an IRB 14000 arm's seventh is `eax_a`).
pub const LINK_ROBOT_AXES: usize = abb_rws::resource::ROBOT_AXES;
pub const LINK_AXES: usize = LINK_ROBOT_AXES + abb_rws::resource::EXTERNAL_AXES;

/// Refuses a robot file whose joints the link cannot carry: fewer than its six robot axes
/// (the commands would move axes the file does not describe) or more than a jointtarget
/// holds (a joint would be dropped from every pose without a word).
fn check_axes(robot: &RobotFile, which: &str) -> Result<(), AcquireError> {
    match robot.joints.len() {
        LINK_ROBOT_AXES..=LINK_AXES => Ok(()),
        n => Err(bad(format!(
            "{which}: {n} joints, but the ABB link (EGM and the RWS jointtarget) carries \
             {LINK_ROBOT_AXES} robot axes and up to {} external ones after them",
            LINK_AXES - LINK_ROBOT_AXES
        ))),
    }
}

/// The robot file `[acquire] robot_file` names, or the built-in IRB 120; and its text.
fn load_robot_file(acq: &AcquireTable, origin: &str) -> Result<(RobotFile, String), AcquireError> {
    match &acq.robot_file {
        Some(p) => {
            let t = std::fs::read_to_string(p)
                .map_err(|e| bad(format!("{origin}: [acquire] robot_file: {p}: {e}")))?;
            let robot = RobotFile::parse(&t, p).map_err(bad)?;
            check_axes(&robot, &format!("{origin}: [acquire] robot_file {p}"))?;
            Ok((robot, t))
        }
        None => Ok((
            RobotFile::parse(IRB120_NOMINAL, "built-in irb120").map_err(bad)?,
            IRB120_NOMINAL.to_string(),
        )),
    }
}

/// The plan of the log being resumed, its poses still to go checked against the robot.
fn resumed_and_checked(log: &Path, cfg: &Loaded) -> Result<Planned, AcquireError> {
    let planned = resumed_plan(log)?;
    let name = log.display().to_string();
    let rest = &planned.poses[planned.first_pose.min(planned.poses.len())..];
    let acq = &cfg.acq;
    plan::check_all(
        &cfg.robot,
        rest,
        &cfg.plan,
        acq.tool_mm,
        acq.anchor_mm,
        &name,
    )
    .map_err(bad)?;
    Ok(planned)
}

/// The first `n` poses of the pose file `p`, checked against the robot.
fn poses_of_file(p: &Path, n: usize, cfg: &Loaded) -> Result<Vec<Vec<f64>>, AcquireError> {
    let name = p.display().to_string();
    let text = std::fs::read_to_string(p).map_err(|e| bad(format!("{name}: cannot read: {e}")))?;
    let mut poses = plan::read_csv(&text, &name, &cfg.robot).map_err(bad)?;
    poses.truncate(n.max(1));
    let acq = &cfg.acq;
    plan::check_all(
        &cfg.robot,
        &poses,
        &cfg.plan,
        acq.tool_mm,
        acq.anchor_mm,
        &name,
    )
    .map_err(bad)?;
    Ok(poses)
}

fn plan_run(args: &RunArgs, cfg: &Loaded) -> Result<Planned, AcquireError> {
    let (acq, plan_table) = (&cfg.acq, &cfg.plan);
    if let Some(log) = &args.resume {
        return resumed_and_checked(log, cfg);
    }
    let n = args.points.or(plan_table.points).ok_or_else(|| {
        bad(format!(
            "give --points N or [plan] points in {} (or --resume FILE); see --help",
            cfg.origin
        ))
    })?;
    if n > MAX_POINTS {
        return Err(bad(format!(
            "--points {n}: at most {MAX_POINTS} (a plan of days at a point a second)"
        )));
    }
    let mut sigma_mm = Vec::new();
    let poses = match &args.poses {
        Some(p) => poses_of_file(p, n, cfg)?,
        None => {
            if n == 0 {
                return Err(bad("--points must be at least 1"));
            }
            let plan = plan::generate(&cfg.robot, plan_table, acq.tool_mm, acq.anchor_mm, n)
                .map_err(bad)?;
            sigma_mm = plan.sigma_mm;
            plan.poses
        }
    };
    let dir = directory_of(&output_path(args, acq.output_dir.as_deref()));
    if args.resume_unfinished
        && let Some(log) = unfinished_log_of(&dir, &poses)
    {
        tracing::info!(log = %log.display(), "resuming the unfinished log of this plan");
        return resumed_plan(&log);
    }
    Ok(Planned {
        session: acq.session.clone().unwrap_or_else(session_id),
        tares: super::tare::count(&dir),
        groups: Vec::new(),
        poses,
        first_pose: 0,
        resumed_from: None,
        sigma_mm,
    })
}

/// What the plan's robot time is predicted from: the moves at the plan's joint limits (the
/// simulated controller's own with `--sim`), and per pose the settle and measurement
/// windows (run `time_scale` times faster by the simulator, so as long again in its
/// robot time) and `[plan] pose_overhead_s`.
fn timing(args: &RunArgs, cfg: &Loaded) -> Timing {
    let mut limits = plan::joint_limits(&cfg.robot, &cfg.plan);
    let mut scale = 1.0;
    if args.sim {
        let sim = JointLimits {
            speed: cfg.sim.joint_speed_deg_s,
            accel: cfg.sim.joint_accel_deg_s2,
        };
        limits = vec![sim; limits.len()];
        scale = cfg.sim.time_scale;
    }
    let windows_s = (cfg.acq.settle_window_ms + cfg.acq.window_ms) / 1e3 * scale;
    Timing {
        limits,
        per_pose_s: windows_s + cfg.plan.pose_overhead_s,
    }
}

/// Whether two plans are the same poses (to far below any joint's resolution).
fn same_plan(a: &[Vec<f64>], b: &[Vec<f64>]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| p.len() == q.len() && p.iter().zip(q).all(|(x, y)| (x - y).abs() <= 1e-9))
}

/// The newest log in `dir` (finished or `.active`) whose plan is `poses`, if that plan is
/// not done: the run a restart should continue.
fn unfinished_log_of(dir: &Path, poses: &[Vec<f64>]) -> Option<PathBuf> {
    let mut logs: Vec<(std::time::SystemTime, PathBuf)> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let name = p.to_string_lossy();
            name.ends_with(".mcap") || name.ends_with(".mcap.active")
        })
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .collect();
    logs.sort();
    // Only the head of each log is read to find the plan (review item 28); the match alone
    // is read whole.
    let newest = logs.into_iter().rev().find_map(|(_, p)| {
        let run = cablecal_log::reader::read_run(std::fs::File::open(&p).ok()?).ok()??;
        if !same_plan(&run.poses_deg, poses) {
            return None;
        }
        let contents = read_log(&std::fs::read(&p).ok()?, false).ok()?;
        Some((p, contents.run?, contents.points))
    })?;
    let (path, run, points) = newest;
    let next = points
        .iter()
        .map(|p| p.pose_index + 1)
        .max()
        .unwrap_or(run.first_pose);
    (next < run.poses_deg.len()).then_some(path)
}

/// The plan and session of an interrupted run, continuing after its last stored point.
fn resumed_plan(log: &Path) -> Result<Planned, AcquireError> {
    let name = log.display().to_string();
    let bytes = std::fs::read(log).map_err(|e| bad(format!("{name}: cannot read: {e}")))?;
    let contents = read_log(&bytes, false).map_err(|e| bad(format!("{name}: {e}")))?;
    let run = contents.run.expect("read_log refuses logs without /run");
    let tares = super::tare::count(&directory_of(log));
    let session = super::tare::session_after(&run.session, run.tares, tares);
    if session != run.session {
        tracing::warn!(old = %run.session, new = %session, "the indicator was tared since the log began: a new session");
    }
    let first_pose = contents
        .points
        .iter()
        .map(|p| p.pose_index + 1)
        .max()
        .unwrap_or(run.first_pose);
    Ok(Planned {
        session,
        tares,
        groups: run.pose_groups,
        poses: run.poses_deg,
        first_pose,
        resumed_from: Some(name),
        sigma_mm: Vec::new(),
    })
}

/// The directory logs go to by default (`[acquire] output_dir`, `$STATE_DIRECTORY` or
/// `./recordings`). `acquire indicator --tare` counts its tares in the same directory, but
/// never in the `./recordings` fallback (see [`super::tare::directory`]).
fn log_dir(output_dir: Option<&str>) -> PathBuf {
    let state = std::env::var_os("STATE_DIRECTORY");
    super::tare::configured_dir(output_dir, state.as_deref())
        .unwrap_or_else(|| PathBuf::from("recordings"))
}

/// The directory the run's log goes to (that of `--output`, else the configured one).
fn log_directory(args: &RunArgs, cfg: &Loaded) -> PathBuf {
    match &args.output {
        Some(o) => directory_of(o),
        None => log_dir(cfg.acq.output_dir.as_deref()),
    }
}

fn output_path(args: &RunArgs, dir: Option<&str>) -> PathBuf {
    if let Some(o) = &args.output {
        return o.clone();
    }
    let dir = log_dir(dir);
    let stamp = compact_utc(hostclock::Stamp::now().wall_ns);
    // Two starts within a second (a quick restart) get distinct names.
    (1..)
        .map(|k| match k {
            1 => dir.join(format!("acq-{stamp}Z.mcap")),
            k => dir.join(format!("acq-{stamp}Z-{k}.mcap")),
        })
        .find(|p| cablecal_log::recorder::existing_logs(p).is_empty())
        .expect("some name is free")
}

/// Logs are never overwritten: neither the output, nor any split of it, nor their
/// `.active` files may exist.
fn refuse_existing_output(output: &Path) -> Result<(), AcquireError> {
    match cablecal_log::recorder::existing_logs(output).first() {
        Some(p) => Err(bad(format!(
            "{}: exists already; give another --output (logs are never overwritten)",
            p.display()
        ))),
        None => Ok(()),
    }
}

/// The output's directory exists (or is made) and takes a new file: found out before the
/// devices are opened, as bad input (exit 2), not after as a failure worth a restart.
fn check_writable(output: &Path) -> Result<(), AcquireError> {
    let dir = directory_of(output);
    let refuse = |what: &str, e: std::io::Error| {
        bad(format!(
            "{}: {what}: {e} (the log's directory)",
            dir.display()
        ))
    };
    std::fs::create_dir_all(&dir).map_err(|e| refuse("cannot create", e))?;
    let probe = dir.join(format!(".acquire-probe-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| refuse("cannot write", e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The devices of a run, and the simulated cell behind them if it is one.
struct Opened {
    devices: Devices,
    cell: Option<SimCell>,
}

/// Where RWS is and how to log in, and the indicator's port.
struct Endpoints {
    rws: RwsOptions,
    indicator: IndicatorConfig,
    cell: Option<SimCell>,
}

/// Starts the simulated cell, streaming EGM to `egm_addr`.
async fn simulated_endpoints(
    cfg: &Loaded,
    egm_addr: std::net::SocketAddr,
) -> Result<Endpoints, AcquireError> {
    let mut indicator = cfg.indicator.clone();
    let c = SimCell::start(&cfg.sim, egm_addr, &indicator)
        .await
        .map_err(|e| bad(format!("{}: [sim]: {e}", cfg.origin)))?;
    indicator.port = c.indicator_path().display().to_string();
    let (url, cert) = c.rws_url();
    let mut rws = RwsOptions::new(&url, &cfg.robot_cfg.rws_user, "robotics");
    rws.version = abb_rws::version::Version::from_number(cfg.sim.rws_version).unwrap_or_default();
    rws.ca_pem = cert.map(String::into_bytes);
    Ok(Endpoints {
        rws,
        indicator,
        cell: Some(c),
    })
}

/// The configured controller and indicator.
fn real_endpoints(cfg: &Loaded) -> Result<Endpoints, AcquireError> {
    let origin = &cfg.origin;
    let url = cfg.robot_cfg.rws_url.clone().ok_or_else(|| {
        bad(format!(
            "{origin}: [robot] rws_url: needed to command the poses"
        ))
    })?;
    let password = cfg
        .robot_cfg
        .rws_password
        .read()
        .map_err(|e| bad(format!("{origin}: {e}")))?;
    let rws = cfg
        .robot_cfg
        .rws_options(&url, &password)
        .map_err(|e| bad(format!("{origin}: {e}")))?;
    Ok(Endpoints {
        rws,
        indicator: cfg.indicator.clone(),
        cell: None,
    })
}

/// Opens the EGM socket, the indicator and the RWS client: on loopback to the simulated
/// cell with `--sim`, else as configured.
async fn open_devices(args: &RunArgs, cfg: &Loaded) -> Result<Opened, AcquireError> {
    let (bind, controller) = if args.sim {
        let loopback = std::net::Ipv4Addr::LOCALHOST;
        ((loopback, 0).into(), loopback.into())
    } else {
        (cfg.robot_cfg.egm_bind, cfg.robot_cfg.controller)
    };
    let egm = EgmReceiver::bind(bind, controller)
        .await
        .map_err(|e| AcquireError::device(format!("[robot] egm_bind {bind}: cannot listen"), e))?;
    let egm_addr = egm.local_addr().map_err(AcquireError::other)?;
    let ends = if args.sim {
        simulated_endpoints(cfg, egm_addr).await?
    } else {
        real_endpoints(cfg)?
    };
    let indicator_name = ends.indicator.port.clone();
    let indicator = Indicator::open(ends.indicator).map_err(|e| AcquireError::Device {
        message: format!("[indicator] port {e}"),
        source: Some(Box::new(e)),
    })?;
    let mut rws_opts = ends.rws;
    rws_opts.min_interval = Duration::from_secs_f64(cfg.acq.rws_min_interval_ms / 1e3);
    let mut rws = RwsClient::new(rws_opts)
        .map_err(|e| bad(format!("{}: [robot] rws_url: {e}", cfg.origin)))?;
    check_controller(&mut rws, &cfg.origin).await?;
    let devices = Devices {
        egm,
        egm_name: format!("{egm_addr} (accepting {controller})"),
        indicator,
        indicator_name,
        rws,
    };
    Ok(Opened {
        devices,
        cell: ends.cell,
    })
}

/// Logs in to RWS and reads the CalibStep module's counters before anything is recorded:
/// refused credentials or a missing module are bad configuration (exit 2, found at start,
/// not after hours of retries); an unreachable controller is a missing device (exit 4).
async fn check_controller(rws: &mut RwsClient, origin: &str) -> Result<(), AcquireError> {
    use abb_rws::client::{RwsError, STEP_MODULE};
    for symbol in ["command", "done", "target"] {
        match rws.read_symbol(STEP_MODULE, symbol).await {
            Ok(_) => {}
            Err(e @ RwsError::Unauthorized { .. }) => {
                return Err(bad(format!(
                    "{origin}: [robot] rws_user / rws_password_file: {e}"
                )));
            }
            Err(e @ (RwsError::Transport { .. } | RwsError::Busy { .. })) => {
                return Err(AcquireError::device(
                    "[robot] rws_url: the controller does not answer",
                    e,
                ));
            }
            Err(e) => {
                return Err(bad(format!(
                    "{origin}: the controller has no {STEP_MODULE}/{symbol} ({e}): load config/rapid/CalibStep.mod into a task and start it"
                )));
            }
        }
    }
    Ok(())
}

/// The `run` metadata record.
#[derive(Serialize)]
struct RunMeta {
    session: String,
    software: String,
    poses_planned: usize,
    first_pose: usize,
    resumed_from: String,
    simulated: bool,
}

/// The `robot_model` metadata record.
#[derive(Serialize)]
struct RobotMeta {
    name: String,
    toml: String,
}

/// The `session` metadata record.
#[derive(Serialize)]
struct SessionMeta {
    id: String,
    tool_mm: String,
    anchor_guess_mm: String,
    tare_events: u32,
}

/// The `simulation` metadata record.
#[derive(Serialize)]
struct SimulationMeta {
    sim_toml: String,
}

/// A metadata record (MCAP metadata are string maps) from a serialisable struct.
fn record(name: &str, value: impl Serialize) -> (String, BTreeMap<String, String>) {
    let map = match serde_json::to_value(value) {
        Ok(serde_json::Value::Object(m)) => m
            .into_iter()
            .map(|(k, v)| match v {
                serde_json::Value::String(s) => (k, s),
                v => (k, v.to_string()),
            })
            .collect(),
        _ => BTreeMap::new(),
    };
    (name.to_string(), map)
}

/// The metadata at the head of every file of the run.
fn metadata(
    args: &RunArgs,
    cfg: &Loaded,
    planned: &Planned,
) -> Vec<(String, BTreeMap<String, String>)> {
    let mut out = vec![
        record(
            "run",
            RunMeta {
                session: planned.session.clone(),
                software: format!("cablecal {}", env!("CARGO_PKG_VERSION")),
                poses_planned: planned.poses.len(),
                first_pose: planned.first_pose,
                resumed_from: planned.resumed_from.clone().unwrap_or_default(),
                simulated: args.sim,
            },
        ),
        record(
            "robot_model",
            RobotMeta {
                name: cfg.robot.name.clone(),
                toml: cfg.robot_toml.clone(),
            },
        ),
        record(
            "session",
            SessionMeta {
                id: planned.session.clone(),
                tool_mm: format!("{:?}", cfg.acq.tool_mm),
                anchor_guess_mm: format!("{:?}", cfg.acq.anchor_mm),
                tare_events: planned.tares as u32,
            },
        ),
    ];
    if args.sim {
        let sim_toml = toml::to_string(&cfg.sim).unwrap_or_default();
        out.push(record("simulation", SimulationMeta { sim_toml }));
        out.extend(sim_truth(&cfg.sim));
    }
    out
}

/// The simulated cell's hidden truth as a metadata record, for `calibrate` to measure its
/// result against ([`SimTruth`]); `None` if the true robot cannot be loaded (the cell
/// itself then refuses to start).
fn sim_truth(sim: &SimTable) -> Option<(String, BTreeMap<String, String>)> {
    let loaded = TrueRobot::load(&sim.true_robot, sim.true_anchor_mm, sim.true_tool_mm).ok()?;
    let truth = SimTruth {
        robot_toml: sim
            .with_joint_errors(loaded.robot)
            .to_toml("the simulated cell's true arm"),
        anchor_mm: sim.true_anchor_mm,
        tool_mm: sim.true_tool_mm,
    };
    let json = serde_json::to_string(&truth).ok()?;
    Some((
        SIM_TRUTH_METADATA.to_string(),
        BTreeMap::from([(SIM_TRUTH_KEY.to_string(), json)]),
    ))
}

/// How the log files are written, from `[acquire]`.
fn recorder_options(acq: &AcquireTable) -> RecorderOptions {
    let compression = match acq.compression.as_str() {
        "zstd" => Some(mcap::Compression::Zstd),
        "lz4" => Some(mcap::Compression::Lz4),
        _ => None,
    };
    RecorderOptions {
        compression,
        flush_interval: Duration::from_millis(acq.flush_interval_ms),
        split_bytes: (acq.split_size_mb > 0.0).then_some((acq.split_size_mb * 1048576.0) as u64),
        split_after: (acq.split_duration_s > 0.0)
            .then(|| Duration::from_secs_f64(acq.split_duration_s)),
    }
}

/// The configuration as written, and the nominal robot (with the configured cable point
/// and anchor guess) as URDF, attached to every file of the run.
fn head_attachments(cfg: &Loaded) -> Vec<HeadAttachment> {
    let config_name = Path::new(&cfg.origin)
        .file_name()
        .map_or("acquire.toml".into(), |n| n.to_string_lossy().into_owned());
    let mut robot = cfg.robot.clone();
    robot.cable.tool_mm = cfg.acq.tool_mm;
    robot.cable.anchor_mm = Some(cfg.acq.anchor_mm);
    vec![
        HeadAttachment {
            name: config_name,
            media_type: "application/toml".into(),
            text: cfg.text.clone(),
        },
        HeadAttachment {
            name: "robot.urdf".into(),
            media_type: "application/xml".into(),
            text: urdf::urdf(&robot, "nominal"),
        },
    ]
}

/// Everything the run loop needs besides the devices.
fn run_setup(args: &RunArgs, cfg: Loaded, planned: Planned, output: PathBuf) -> RunSetup {
    let groups = plan_groups(&cfg.robot, &planned);
    let head = FileHead {
        metadata: metadata(args, &cfg, &planned),
        attachments: head_attachments(&cfg),
    };
    let acq = cfg.acq;
    RunSetup {
        session: planned.session,
        poses: planned.poses,
        first_pose: planned.first_pose,
        resumed_from: planned.resumed_from,
        window: WindowOptions {
            joints: cfg.robot.joints.len(),
            ..acq.window_options()
        },
        move_timeout: Duration::from_secs_f64(acq.move_timeout_s),
        pose_timeout: Duration::from_secs_f64(acq.pose_timeout_s),
        startup_timeout: Duration::from_secs(10),
        output,
        recorder: recorder_options(&acq),
        head,
        robot_toml: cfg.robot_toml,
        unit: cfg.indicator.unit.clone(),
        tool_mm: acq.tool_mm,
        anchor_mm: acq.anchor_mm,
        tares: planned.tares,
        groups,
        view: View::new(&cfg.robot, acq.tool_mm, acq.anchor_mm, acq.foxglove_hz),
        live: None,
        stop: StopRules::default(),
    }
}

/// The run's stop rules: `--until-sigma` (else `[plan] until_sigma_mm`), refused if the
/// plan's own prediction says its poses cannot reach it, `--max-cell-minutes` (else
/// `[plan] max_cell_minutes`), and the online calibration that follows the sigma.
fn stop_rules(args: &RunArgs, cfg: &Loaded, planned: &Planned) -> Result<StopRules, AcquireError> {
    let until = args.until_sigma_mm.or(cfg.plan.until_sigma_mm);
    if let Some(target) = until {
        if !(target.is_finite() && target > 0.0) {
            return Err(bad(format!(
                "--until-sigma {target}: not a sigma above zero"
            )));
        }
        if let Some(best) = planned.sigma_mm.last()
            && target < *best
        {
            return Err(bad(format!(
                "--until-sigma {target} mm: the plan's {} poses predict {best:.4} mm at best ([plan] noise_mm {} mm); plan more points or aim higher",
                planned.poses.len(),
                cfg.plan.noise_mm
            )));
        }
    }
    let max_cell_s = args
        .max_cell_minutes
        .or(cfg.plan.max_cell_minutes)
        .map(|m| m * 60.0);
    let mut robot = cfg.robot.clone();
    robot.cable.tool_mm = cfg.acq.tool_mm;
    robot.cable.anchor_mm = Some(cfg.acq.anchor_mm);
    Ok(StopRules {
        until_sigma_mm: until,
        max_cell_s,
        online: Some((robot, cfg.plan.compliance)),
    })
}

/// The plan's pose groups: those its log recorded, or clusters of nearby wrist orientations
/// (`cablecal_model::cluster::wrist_groups` over the joint ranges).
fn plan_groups(robot: &RobotFile, planned: &Planned) -> Vec<usize> {
    if planned.groups.len() == planned.poses.len() {
        return planned.groups.clone();
    }
    let spans: Vec<f64> = robot.joints.iter().map(|j| j.max_deg - j.min_deg).collect();
    cablecal_model::cluster::wrist_groups(&planned.poses, &spans, 1)
}

/// The fresh plan `acquire` would run with these arguments (`acquire plan`), with its pose
/// groups and the configuration it came from.
pub fn plan_of(args: &RunArgs) -> Result<super::plan_export::PlanPreview, AcquireError> {
    if args.resume.is_some() || args.resume_unfinished {
        return Err(bad(
            "acquire plan: a resumed run has no new plan; give --points N",
        ));
    }
    let cfg = load_configuration(args)?;
    let planned = plan_run(args, &cfg)?;
    let groups = plan_groups(&cfg.robot, &planned);
    let home = vec![0.0; cfg.robot.joints.len()];
    let predicted_s = timing(args, &cfg).tour_s(&home, &planned.poses);
    Ok(super::plan_export::PlanPreview {
        poses: planned.poses,
        groups,
        origin: cfg.origin,
        robot: cfg.robot.name,
        predicted_s,
        sigma_mm: planned.sigma_mm.last().copied(),
    })
}

/// The live view of `--live ADDR`, listening before the devices are opened so that a
/// viewer can connect before the first message.
fn start_live_view(
    addr: Option<std::net::SocketAddr>,
    session: &str,
) -> Result<Option<LiveView>, AcquireError> {
    let Some(addr) = addr else {
        return Ok(None);
    };
    let view = LiveView::start(addr, format!("acquire {session}"))
        .map_err(|e| bad(format!("--live {addr}: cannot listen: {e}")))?;
    tracing::info!(url = %format!("ws://{}", view.addr()), "live view: open it in Foxglove (Open connection, Foxglove WebSocket)");
    Ok(Some(view))
}

/// Runs `acquire` with these arguments until the plan is done or `shutdown`.
pub async fn acquire(
    args: RunArgs,
    shutdown: impl Future<Output = ()>,
) -> Result<RunSummary, AcquireError> {
    let cfg = load_configuration(&args)?;
    // The log directory is the run's until it ends; a run that may resume a log there
    // owns it before it looks for one.
    let dir = log_directory(&args, &cfg);
    let lock = || super::dir_lock::lock_log_dir(&dir);
    let early = match args.resume_unfinished {
        true => Some(lock()?),
        false => None,
    };
    let planned = plan_run(&args, &cfg)?;
    let stop = stop_rules(&args, &cfg, &planned)?;
    let output = output_path(&args, cfg.acq.output_dir.as_deref());
    refuse_existing_output(&output)?;
    check_writable(&output)?;
    let _dir_lock = match early {
        Some(l) => l,
        None => lock()?,
    };
    let live = start_live_view(args.live, &planned.session)?;
    let opened = open_devices(&args, &cfg).await?;
    let mut setup = run_setup(&args, cfg, planned, output);
    setup.live = live.as_ref().map(LiveView::feed);
    setup.stop = stop;
    if setup.first_pose >= setup.poses.len() {
        if let Some(c) = opened.cell {
            c.stop();
        }
        return Err(bad("the resumed run's plan is already complete"));
    }
    let mut console = Console::new(args.progress);
    let result = run(&setup, opened.devices, shutdown, &mut console).await;
    if let Some(c) = opened.cell {
        c.stop();
    }
    result.map_err(|e| match e {
        RunError::Device(message) => AcquireError::Device {
            message,
            source: None,
        },
        RunError::Record(r) => r.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_the_link_cannot_carry_is_refused_by_name() {
        let mut robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        assert!(check_axes(&robot, "irb120").is_ok());
        // A seventh axis is the first external one.
        robot.joints.push(robot.joints[5].clone());
        assert!(check_axes(&robot, "seven").is_ok());
        robot.joints.resize(13, robot.joints[5].clone());
        let e = check_axes(&robot, "cell.toml: [acquire] robot_file many.toml").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        let text = e.to_string();
        assert!(
            text.contains("many.toml") && text.contains("13 joints"),
            "{text}"
        );
        robot.joints.truncate(5);
        assert!(check_axes(&robot, "five").is_err());
    }
}

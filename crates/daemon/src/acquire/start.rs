//! `acquire --points N` / `--sim` / `--resume FILE`: turns the command line and the
//! configuration into a run (plan, session, output file, devices) and runs it. Bad input
//! and missing devices are told apart from failures, for systemd's restart policy.

use super::config::{AcquireFile, DEFAULT_PATH, SIM};
use super::observe::Console;
use super::plan;
use super::run::{Devices, RunError, RunSetup, RunSummary, run};
use crate::sim::cell::SimCell;
use abb_egm::EgmReceiver;
use abb_rws::client::{RwsClient, RwsOptions};
use cablecal_log::reader::read_log;
use cablecal_log::recorder::{FileHead, RecorderOptions};
use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};
use drawstring::Indicator;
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
    pub progress: bool,
}

/// Why a run did not happen or did not finish; each maps to its own exit code.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// Bad configuration, arguments or input files (exit 2).
    #[error("{0}")]
    BadInput(String),
    /// A device is missing or does not answer (exit 4).
    #[error("{0}")]
    Device(String),
    /// Anything else (exit 1): transient, worth a restart.
    #[error(transparent)]
    Failed(#[from] anyhow::Error),
}

impl StartError {
    pub fn exit_code(&self) -> u8 {
        match self {
            StartError::BadInput(_) => 2,
            StartError::Device(_) => 4,
            StartError::Failed(_) => 1,
        }
    }
}

fn bad(e: impl std::fmt::Display) -> StartError {
    StartError::BadInput(e.to_string())
}

/// What the plan and session come from: a fresh plan or the log of an interrupted run.
struct Planned {
    session: String,
    poses: Vec<Vec<f64>>,
    first_pose: usize,
    resumed_from: Option<String>,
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

fn plan_run(
    args: &RunArgs,
    file: &AcquireFile,
    origin: &str,
    robot: &RobotFile,
) -> Result<Planned, StartError> {
    let (acq, plan_table, _) = file.run_tables(origin).map_err(bad)?;
    if let Some(log) = &args.resume {
        let name = log.display().to_string();
        let bytes = std::fs::read(log).map_err(|e| bad(format!("{name}: cannot read: {e}")))?;
        let contents = read_log(&bytes, false).map_err(|e| bad(format!("{name}: {e}")))?;
        let run = contents.run.expect("read_log refuses logs without /run");
        let first_pose = contents
            .points
            .iter()
            .map(|p| p.pose_index + 1)
            .max()
            .unwrap_or(run.first_pose);
        return Ok(Planned {
            session: run.session,
            poses: run.poses_deg,
            first_pose,
            resumed_from: Some(name),
        });
    }
    let n = args
        .points
        .ok_or_else(|| bad("give --points N (or --resume FILE); see --help"))?;
    let poses = match &args.poses {
        Some(p) => {
            let name = p.display().to_string();
            let text =
                std::fs::read_to_string(p).map_err(|e| bad(format!("{name}: cannot read: {e}")))?;
            let mut poses = plan::read_csv(&text, &name, robot).map_err(bad)?;
            poses.truncate(n.max(1));
            poses
        }
        None => {
            if n == 0 {
                return Err(bad("--points must be at least 1"));
            }
            plan::generate(robot, &plan_table, acq.tool_mm, acq.anchor_mm, n).map_err(bad)?
        }
    };
    Ok(Planned {
        session: acq.session.clone().unwrap_or_else(session_id),
        poses,
        first_pose: 0,
        resumed_from: None,
    })
}

fn output_path(args: &RunArgs, dir: Option<&str>) -> PathBuf {
    if let Some(o) = &args.output {
        return o.clone();
    }
    let dir = dir
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("STATE_DIRECTORY").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("recordings"));
    let stamp = compact_utc(hostclock::Stamp::now().wall_ns);
    dir.join(format!("acq-{stamp}Z.mcap"))
}

/// Runs `acquire` with these arguments until the plan is done or `shutdown`.
pub async fn acquire(
    args: RunArgs,
    shutdown: impl Future<Output = ()>,
) -> Result<RunSummary, StartError> {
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
            (
                AcquireFile::parse(&text, &origin).map_err(bad)?,
                origin,
                text,
            )
        }
    };
    let mut indicator_cfg = file.indicator(&origin).map_err(bad)?;
    let robot_cfg = file.robot(&origin).map_err(bad)?;
    let (acq, _, sim) = file.run_tables(&origin).map_err(bad)?;
    let (robot, robot_toml) = match &acq.robot_file {
        Some(p) => {
            let t = std::fs::read_to_string(p)
                .map_err(|e| bad(format!("{origin}: [acquire] robot_file: {p}: {e}")))?;
            (RobotFile::parse(&t, p).map_err(bad)?, t)
        }
        None => (
            RobotFile::parse(IRB120_NOMINAL, "built-in irb120").map_err(bad)?,
            IRB120_NOMINAL.to_string(),
        ),
    };
    let planned = plan_run(&args, &file, &origin, &robot)?;
    let output = output_path(&args, acq.output_dir.as_deref());
    for p in [output.clone(), cablecal_log::recorder::active_path(&output)] {
        if p.exists() {
            return Err(bad(format!(
                "{}: exists already; give another --output (logs are never overwritten)",
                p.display()
            )));
        }
    }

    // Devices: the simulated cell on loopback, or the real ones.
    let bind = if args.sim {
        "127.0.0.1:0".parse().expect("address")
    } else {
        robot_cfg.egm_bind
    };
    let controller = if args.sim {
        "127.0.0.1".parse().expect("address")
    } else {
        robot_cfg.controller
    };
    let egm = EgmReceiver::bind(bind, controller)
        .await
        .map_err(|e| StartError::Device(format!("[robot] egm_bind {bind}: cannot listen: {e}")))?;
    let egm_addr = egm.local_addr().map_err(anyhow::Error::from)?;
    let mut cell = None;
    let mut sim_cert = None;
    let (rws_url, password) = if args.sim {
        let c = SimCell::start(&sim, egm_addr, &indicator_cfg)
            .await
            .map_err(|e| bad(format!("{origin}: [sim]: {e:#}")))?;
        indicator_cfg.port = c.indicator_path().display().to_string();
        let (url, cert) = c.rws_url();
        sim_cert = cert;
        cell = Some(c);
        (url, "robotics".to_string())
    } else {
        let url = robot_cfg.rws_url.clone().ok_or_else(|| {
            bad(format!(
                "{origin}: [robot] rws_url: needed to command the poses"
            ))
        })?;
        let password = robot_cfg
            .rws_password
            .read()
            .map_err(|e| bad(format!("{origin}: {e}")))?;
        (url, password)
    };
    let indicator_name = indicator_cfg.port.clone();
    let unit = indicator_cfg.unit.clone();
    let indicator = Indicator::open(indicator_cfg)
        .map_err(|e| StartError::Device(format!("[indicator] port {e}")))?;
    let mut opts = if args.sim {
        let mut o = RwsOptions::new(&rws_url, &robot_cfg.rws_user, &password);
        o.version = abb_rws::version::Version::from_number(sim.rws_version).unwrap_or_default();
        o.ca_pem = sim_cert.map(String::into_bytes);
        o
    } else {
        robot_cfg
            .rws_options(&rws_url, &password)
            .map_err(|e| bad(format!("{origin}: {e}")))?
    };
    opts.min_interval = Duration::from_secs_f64(acq.rws_min_interval_ms / 1e3);
    let rws = RwsClient::new(opts).map_err(|e| bad(format!("{origin}: [robot] rws_url: {e}")))?;

    let mut metadata = vec![(
        "run".to_string(),
        BTreeMap::from([
            ("session".to_string(), planned.session.clone()),
            (
                "software".to_string(),
                format!("cablecal {}", env!("CARGO_PKG_VERSION")),
            ),
            ("poses_planned".to_string(), planned.poses.len().to_string()),
            ("first_pose".to_string(), planned.first_pose.to_string()),
            (
                "resumed_from".to_string(),
                planned.resumed_from.clone().unwrap_or_default(),
            ),
            ("simulated".to_string(), args.sim.to_string()),
        ]),
    )];
    metadata.push((
        "robot_model".to_string(),
        BTreeMap::from([
            ("name".to_string(), robot.name.clone()),
            ("toml".to_string(), robot_toml.clone()),
        ]),
    ));
    metadata.push((
        "session".to_string(),
        BTreeMap::from([
            ("id".to_string(), planned.session.clone()),
            ("tool_mm".to_string(), format!("{:?}", acq.tool_mm)),
            (
                "anchor_guess_mm".to_string(),
                format!("{:?}", acq.anchor_mm),
            ),
            ("tare_events".to_string(), "0".to_string()),
        ]),
    ));
    if args.sim {
        metadata.push((
            "simulation".to_string(),
            BTreeMap::from([(
                "sim_toml".to_string(),
                toml::to_string(&sim).unwrap_or_default(),
            )]),
        ));
    }
    let compression = match acq.compression.as_str() {
        "zstd" => Some(mcap::Compression::Zstd),
        "lz4" => Some(mcap::Compression::Lz4),
        _ => None,
    };
    let setup = RunSetup {
        session: planned.session,
        poses: planned.poses,
        first_pose: planned.first_pose,
        resumed_from: planned.resumed_from,
        window: acq.window_options(),
        move_timeout: Duration::from_secs_f64(acq.move_timeout_s),
        pose_timeout: Duration::from_secs_f64(acq.pose_timeout_s),
        startup_timeout: Duration::from_secs(10),
        output,
        recorder: RecorderOptions {
            compression,
            flush_interval: Duration::from_millis(acq.flush_interval_ms),
            split_bytes: (acq.split_size_mb > 0.0)
                .then_some((acq.split_size_mb * 1048576.0) as u64),
            split_after: (acq.split_duration_s > 0.0)
                .then(|| Duration::from_secs_f64(acq.split_duration_s)),
        },
        head: FileHead {
            metadata,
            config_name: Path::new(&origin)
                .file_name()
                .map_or("acquire.toml".into(), |n| n.to_string_lossy().into_owned()),
            config_toml: text,
        },
        robot_toml,
        unit,
        tool_mm: acq.tool_mm,
        anchor_mm: acq.anchor_mm,
    };
    if setup.first_pose >= setup.poses.len() {
        return Err(bad("the resumed run's plan is already complete"));
    }
    let devices = Devices {
        egm,
        egm_name: format!("{egm_addr} (accepting {controller})"),
        indicator,
        indicator_name,
        rws,
    };
    let mut console = Console::new(args.progress);
    let result = run(&setup, devices, shutdown, &mut console).await;
    if let Some(c) = cell {
        c.stop();
    }
    result.map_err(|e| match e {
        RunError::Device(m) => StartError::Device(m),
        RunError::Record(r) => StartError::Failed(r.into()),
    })
}

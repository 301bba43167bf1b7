//! `acquire`: the acquisition daemon's command line: the measurement run (`--points N`,
//! `--sim`, `--resume FILE`) and the commissioning commands.

use cablecal_daemon::acquire::commission::{
    read_indicator, read_robot, read_rws_joints, run_sim_indicator, tare_indicator,
};
use cablecal_daemon::acquire::config::{AcquireFile, DEFAULT_PATH, EXAMPLE};
use cablecal_daemon::acquire::plan_export;
use cablecal_daemon::acquire::start::{RunArgs, acquire, plan_of};
use cablecal_daemon::error::AcquireError;
use cablecal_daemon::sim::robot::run_sim_robot;
use clap::{Parser, Subcommand};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[macro_use]
extern crate cablecal;
use cablecal::{cli, console, files};

/// Examples and exit codes, after the options in `--help`.
const AFTER_HELP: &str = "\
Examples:
  acquire --sim --points 2000 --output cell.mcap
      the built-in simulated cell: no hardware, no configuration file
  acquire --config /etc/acquire/acquire.toml --points 2000
      a real cell (what the systemd unit runs)
  acquire --config /etc/acquire/acquire.toml --resume recordings/acq-20261216T061515Z.mcap.active
      continue an interrupted run's plan in a new file of the same session

Exit codes:
  0  the plan is done (or stopped by SIGTERM after the current point)
  1  a failure worth a restart
  2  bad configuration, input or usage (the message names the key, file or flag)
  3  the plan finished with poses given up
  4  a device missing or silent at start";

#[derive(Debug, Parser)]
#[command(
    name = "acquire",
    version,
    about = "Robot calibration data acquisition",
    after_help = AFTER_HELP
)]
struct Cli {
    /// Print the documented default configuration and exit.
    #[arg(long)]
    print_default_config: bool,
    /// Configuration file, for the run and every subcommand (default
    /// /etc/acquire/acquire.toml; with --sim, the built-in simulated cell's; for the
    /// simulators, their built-in settings).
    #[arg(short, long, env = "ACQUIRE_CONFIG", global = true)]
    config: Option<PathBuf>,
    /// Measure N points (a generated plan of N poses, or the first N of --poses); 1 to
    /// 100000.
    #[arg(short = 'n', long, help_heading = "Run")]
    points: Option<usize>,
    /// Stop once the online calibration predicts a position sigma of at most MM over the
    /// workspace (and enough points identify its parameters); --points is then the most
    /// the run measures. Overrides [plan] until_sigma_mm.
    #[arg(long, value_name = "MM", value_parser = positive, help_heading = "Run")]
    until_sigma: Option<f64>,
    /// Stop once the run has cost this much robot time, minutes. Overrides [plan]
    /// max_cell_minutes.
    #[arg(long, value_name = "MINUTES", value_parser = positive, help_heading = "Run")]
    max_cell_minutes: Option<f64>,
    /// Run the whole simulated cell (robot controller and indicator) on loopback.
    #[arg(long, help_heading = "Run")]
    sim: bool,
    /// Poses to measure from a CSV file (joint angles in degrees, one pose per line).
    #[arg(long, help_heading = "Run")]
    poses: Option<PathBuf>,
    /// Output file (default: acq-TIME.mcap in [acquire] output_dir, $STATE_DIRECTORY or ./recordings).
    #[arg(short, long, help_heading = "Run")]
    output: Option<PathBuf>,
    /// Continue an interrupted run's plan after its last stored point, in a new file of
    /// the same session.
    #[arg(long, help_heading = "Run")]
    resume: Option<PathBuf>,
    /// If the log directory holds a log of the same plan that is not done (a crash, a
    /// stop, a failed start), resume the newest one instead of starting anew; what the
    /// systemd unit runs, so that a restart continues the plan.
    #[arg(long, help_heading = "Run", conflicts_with = "resume")]
    resume_unfinished: bool,
    /// No progress bar on a terminal.
    #[arg(long, help_heading = "Run")]
    no_progress: bool,
    /// Stream the run live to Foxglove (its WebSocket protocol) from this address, e.g.
    /// 127.0.0.1:8765; off by default. The same channels as the log, which it does not
    /// change.
    #[arg(long, value_name = "ADDR", help_heading = "Run")]
    live: Option<SocketAddr>,
    #[command(flatten)]
    verbosity: cli::Verbosity,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Read the drawstring indicator N times and print each reading, then a summary.
    Indicator {
        #[arg(long, default_value_t = 10)]
        count: u64,
        /// Print readings as JSON lines (the summary goes to standard error).
        #[arg(long)]
        json: bool,
        /// Send the configured tare (zero) command instead of reading, and count it in the
        /// log directory (--log-dir, else [acquire] output_dir, else $STATE_DIRECTORY), so
        /// that a resumed run starts a new session.
        #[arg(long)]
        tare: bool,
        /// The log directory the tare concerns (the service's is /var/lib/acquire).
        #[arg(long, value_name = "DIR", requires = "tare")]
        log_dir: Option<PathBuf>,
    },
    /// Listen to the robot's EGM stream and print joint readings, then a summary.
    Robot {
        #[arg(long, default_value_t = 250)]
        count: u64,
        /// Print readings as JSON lines (the summary goes to standard error).
        #[arg(long)]
        json: bool,
    },
    /// Run the simulated robot controller (its EGM stream) standalone on loopback.
    SimRobot {
        /// Where to send the EGM stream (default: the config's egm_bind on loopback, or 127.0.0.1:6510).
        #[arg(long)]
        egm_target: Option<String>,
        /// Where the simulated RWS server listens (default: a free loopback port).
        #[arg(long)]
        rws_listen: Option<String>,
        /// RWS 1 (HTTP, digest) or 2 (HTTPS with a self-signed certificate, basic auth).
        #[arg(long, default_value_t = 1)]
        rws_version: u8,
        /// With --rws-version 2: where to write the server's certificate (PEM), for clients
        /// to pin (default: a file in the temporary directory).
        #[arg(long)]
        rws_cert: Option<PathBuf>,
    },
    /// Run the simulated indicator standalone and print its serial port's path.
    SimIndicator,
    #[command(flatten)]
    Generate(cli::Generate),
    /// Write a log's joint stream (sensor_msgs/msg/JointState, radians) and cable length
    /// (std_msgs/msg/Float64, metres) as a ROS 2 bag in MCAP (CDR, ros2msg schemas), for
    /// `ros2 bag info/play`; `calibrate` reads such a bag back.
    ExportRos2 {
        /// The log of `acquire` (.mcap, also a cut-off .mcap.active).
        log: PathBuf,
        /// The bag to write (refused if it exists, unless --force).
        out: PathBuf,
        /// Replace the bag if it exists.
        #[arg(long)]
        force: bool,
    },
    /// Write the pose plan `acquire --points N` would run (same configuration, same poses,
    /// same order) as CSV (read back by --poses) or as a RAPID module to review in
    /// RobotStudio; nothing moves.
    Plan {
        /// Poses to plan (as the run's --points; default the configuration's [plan] points).
        #[arg(short = 'n', long)]
        points: Option<usize>,
        /// The built-in simulated cell's configuration (as the run's --sim).
        #[arg(long)]
        sim: bool,
        /// Plan from these poses instead of generating them (as the run's --poses).
        #[arg(long)]
        poses: Option<PathBuf>,
        /// Where to write the plan: FILE.csv or FILE.mod.
        #[arg(long, value_name = "FILE")]
        export: PathBuf,
        /// Replace the --export file if it exists (default: refuse it).
        #[arg(long)]
        force: bool,
    },
}

/// The configuration file of a subcommand that needs one.
fn config_path(cli_config: &Option<PathBuf>) -> PathBuf {
    cli_config
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_PATH))
}

fn load_file(path: &Path) -> Result<AcquireFile, AcquireError> {
    AcquireFile::load(path).map_err(AcquireError::bad)
}

fn load_indicator(path: &Path) -> Result<drawstring::IndicatorConfig, AcquireError> {
    load_file(path)?
        .indicator(&path.display().to_string())
        .map_err(AcquireError::bad)
}

/// `acquire export-ros2`: the log's streams as a ROS 2 bag.
fn export_ros2(log: &Path, out: &Path, force: bool) -> Result<(), AcquireError> {
    files::check_outputs(&[("the bag", out)], &[log], force).map_err(AcquireError::bad)?;
    let bytes = std::fs::read(log)
        .map_err(|e| AcquireError::bad(format!("{}: cannot read: {e}", log.display())))?;
    // The joints as the run's robot file names them (joint_1, ... by default).
    let names: Vec<String> = cablecal_log::reader::read_log(&bytes, false)
        .ok()
        .and_then(|l| l.run)
        .and_then(|r| {
            cablecal_model::robot::RobotFile::parse(&r.robot_toml, "the log's robot file").ok()
        })
        .map(|r| r.joint_names())
        .unwrap_or_else(|| (1..=16).map(|k| format!("joint_{k}")).collect());
    let (bag, counts) = cablecal_log::ros2::export(&bytes, &names)
        .map_err(|e| AcquireError::bad(format!("{}: {e}", log.display())))?;
    if counts.joint_states == 0 {
        return Err(AcquireError::bad(format!(
            "{}: no EGM messages to export",
            log.display()
        )));
    }
    let written = match force {
        true => files::write_atomically(out, &bag),
        false => files::write_new(out, &bag),
    };
    written.map_err(|e| match e.kind() {
        std::io::ErrorKind::AlreadyExists => AcquireError::bad(format!(
            "{}: exists; refused, never overwritten",
            out.display()
        )),
        _ => AcquireError::failed(format!("{}: cannot write", out.display()), e),
    })?;
    say!(
        "wrote {}: {} joint states on {}, {} cable lengths on {}{}",
        out.display(),
        counts.joint_states,
        cablecal_log::ros2::JOINT_TOPIC,
        counts.lengths,
        cablecal_log::ros2::LENGTH_TOPIC,
        if counts.skipped > 0 {
            format!(" ({} unreadable messages skipped)", counts.skipped)
        } else {
            String::new()
        }
    );
    if let Some(why) = &counts.cut_off {
        tell!(
            "acquire: warning: {}: {why}; exported what came before",
            log.display()
        );
    }
    Ok(())
}

/// The closing summary: on standard error when standard output carries JSON lines.
fn print_summary(json: bool, text: &str) {
    if json {
        tell!("{text}");
    } else {
        say!("{text}");
    }
}

/// SIGTERM and SIGINT, caught from the start of the process: a stop that comes while the
/// devices are being opened or the run waits for them ends the run cleanly instead of
/// killing the process with a half-written log.
struct Shutdown {
    term: Option<tokio::signal::unix::Signal>,
    int: Option<tokio::signal::unix::Signal>,
}

impl Shutdown {
    /// Installs the handlers (inside the runtime).
    fn install() -> Shutdown {
        use tokio::signal::unix::{SignalKind, signal};
        Shutdown {
            term: signal(SignalKind::terminate()).ok(),
            int: signal(SignalKind::interrupt()).ok(),
        }
    }

    /// Resolves at the first SIGTERM or SIGINT.
    async fn wait(mut self) {
        let term = async {
            match self.term.as_mut() {
                Some(s) => drop(s.recv().await),
                None => std::future::pending().await,
            }
        };
        let int = async {
            match self.int.as_mut() {
                Some(s) => drop(s.recv().await),
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = term => {}
            _ = int => {}
        }
    }
}

/// A number above zero (a NaN, an infinity, zero or less is refused, naming the value).
fn positive(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{text:?} is not a number above zero")),
    }
}

/// `acquire [--sim] --points N | --resume FILE`: the measurement run.
async fn measure(cli: Cli, shutdown: Shutdown) -> Result<(), AcquireError> {
    let args = RunArgs {
        config: cli.config,
        sim: cli.sim,
        points: cli.points,
        poses: cli.poses,
        output: cli.output,
        resume: cli.resume,
        resume_unfinished: cli.resume_unfinished,
        progress: !cli.no_progress && !cli.verbosity.quiet,
        live: cli.live,
        until_sigma_mm: cli.until_sigma,
        max_cell_minutes: cli.max_cell_minutes,
    };
    let summary = acquire(args, shutdown.wait()).await?;
    let files: Vec<String> = summary
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    tell!(
        "acquire: {} points stored, {} windows measured again, {} poses given up{}; log: {}",
        summary.points,
        summary.remeasured,
        summary.poses_failed,
        if summary.interrupted {
            " (stopped before the end of the plan)"
        } else {
            ""
        },
        files.join(", ")
    );
    tell!("acquire: stopped: {}", summary.stop_reason);
    let c = &summary.cell_time;
    let share = |part: f64| 100.0 * part / c.total_s.max(1e-9);
    tell!(
        "acquire: robot time {} on the {} clock: moving {:.0}%, settling {:.0}%, measuring {:.0}%, re-measuring {:.0}%",
        cablecal_daemon::acquire::observe::minutes(c.total_s),
        c.clock,
        share(c.moving_s),
        share(c.settling_s),
        share(c.measuring_s),
        share(c.remeasuring_s)
    );
    if summary.poses_failed > 0 {
        return Err(AcquireError::PosesFailed(summary.poses_failed));
    }
    Ok(())
}

/// `acquire indicator`: poll (or tare) the indicator.
async fn indicator(
    config: &Path,
    count: u64,
    json: bool,
    tare: Option<Option<PathBuf>>,
    shutdown: Shutdown,
) -> Result<(), AcquireError> {
    let cfg = load_indicator(config)?;
    if let Some(flag) = tare {
        // Counted where the daemon looks, so that a resumed run starts a new session; the
        // directory is settled before anything is sent.
        let output_dir = load_file(config)?.acquire.and_then(|a| a.output_dir);
        let state = std::env::var_os("STATE_DIRECTORY");
        let dir = cablecal_daemon::acquire::tare::directory(
            flag.as_deref(),
            output_dir.as_deref(),
            state.as_deref(),
        )
        .map_err(AcquireError::bad)?;
        tare_indicator(cfg).await?;
        let n = cablecal_daemon::acquire::tare::record(&dir).map_err(|e| {
            AcquireError::failed(format!("{}: cannot count the tare", dir.display()), e)
        })?;
        say!("tare command sent (tare {n} counted in {})", dir.display());
        return Ok(());
    }
    let mut out = std::io::stdout();
    let summary = read_indicator(cfg, count, json, &mut out, shutdown.wait()).await?;
    print_summary(json, &summary.describe());
    Ok(())
}

/// `acquire robot`: the RWS joint target, then the EGM stream.
async fn robot(
    config: &Path,
    count: u64,
    json: bool,
    shutdown: Shutdown,
) -> Result<(), AcquireError> {
    let origin = config.display().to_string();
    let cfg = load_file(config)?
        .robot(&origin)
        .map_err(AcquireError::bad)?;
    if cfg.rws_url.is_some() {
        let password = cfg.rws_password.read().map_err(AcquireError::bad)?;
        let q = read_rws_joints(&cfg, &password).await?;
        let q: Vec<String> = q.iter().map(|v| format!("{v:.4}")).collect();
        print_summary(json, &format!("RWS joint target: [{}] deg", q.join(", ")));
    }
    let mut out = std::io::stdout();
    let summary = read_robot(&cfg, count, json, &mut out, shutdown.wait()).await?;
    print_summary(json, &summary.describe());
    Ok(())
}

/// Where `acquire sim-robot` streams EGM to: `--egm-target`, the configuration's
/// `egm_bind` (on loopback if unspecified), or 127.0.0.1:6510.
fn egm_target(flag: Option<String>, config: Option<&Path>) -> Result<SocketAddr, AcquireError> {
    if let Some(t) = flag {
        return t
            .parse()
            .map_err(|_| AcquireError::bad(format!("--egm-target {t:?} is not HOST:PORT")));
    }
    let Some(p) = config else {
        return Ok(SocketAddr::from(([127, 0, 0, 1], 6510)));
    };
    let r = load_file(p)?
        .robot(&p.display().to_string())
        .map_err(AcquireError::bad)?;
    let ip = if r.egm_bind.ip().is_unspecified() {
        std::net::Ipv4Addr::LOCALHOST.into()
    } else {
        r.egm_bind.ip()
    };
    Ok(SocketAddr::new(ip, r.egm_bind.port()))
}

/// Prints where the simulated controller serves, once it does.
fn announce_sim_robot(target: SocketAddr, cert_path: &Path, rws: Option<(String, Option<String>)>) {
    say!("EGM target: {target}");
    match rws {
        Some((url, None)) => {
            say!("RWS 1.0: {url} (user \"Default User\", password \"robotics\")")
        }
        Some((url, Some(pem))) => match std::fs::write(cert_path, pem) {
            Ok(()) => say!(
                "RWS 2.0: {url} (user \"Default User\", password \"robotics\", certificate {})",
                cert_path.display()
            ),
            Err(e) => note!("acquire: error: cannot write {}: {e}", cert_path.display()),
        },
        None => {}
    }
    let _ = std::io::Write::flush(&mut std::io::stdout());
}

/// `acquire sim-robot`: the simulated controller, standalone.
async fn sim_robot(
    config: Option<&Path>,
    egm_flag: Option<String>,
    rws_listen: Option<String>,
    rws_version: u8,
    rws_cert: Option<PathBuf>,
    shutdown: Shutdown,
) -> Result<(), AcquireError> {
    let version = abb_rws::version::Version::from_number(rws_version)
        .ok_or_else(|| AcquireError::bad(format!("--rws-version {rws_version}: 1 or 2")))?;
    let cert_path = rws_cert.unwrap_or_else(|| {
        std::env::temp_dir().join(format!("acquire-sim-rws-{}.pem", std::process::id()))
    });
    let rws: SocketAddr = rws_listen
        .as_deref()
        .unwrap_or("127.0.0.1:0")
        .parse()
        .map_err(|_| AcquireError::bad(format!("--rws-listen {rws_listen:?} is not HOST:PORT")))?;
    let target = egm_target(egm_flag, config)?;
    let ready = |rws| announce_sim_robot(target, &cert_path, rws);
    run_sim_robot(target, Some(rws), version, ready, shutdown.wait()).await
}

/// `acquire sim-indicator`: the simulated indicator, standalone.
async fn sim_indicator(config: Option<&Path>, shutdown: Shutdown) -> Result<(), AcquireError> {
    let cfg = match config {
        Some(p) => load_indicator(p)?,
        None => AcquireFile::parse(EXAMPLE, "built-in example")
            .map_err(AcquireError::bad)?
            .indicator("built-in example")
            .map_err(AcquireError::bad)?,
    };
    let dir = std::env::temp_dir().join(format!("acquire-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let ready = |path: &Path| {
        say!("{}", path.display());
        let _ = std::io::Write::flush(&mut std::io::stdout());
    };
    let result = run_sim_indicator(cfg, &dir, ready, shutdown.wait()).await;
    let _ = std::fs::remove_dir_all(&dir);
    result
}

async fn run(mut cli: Cli) -> Result<(), AcquireError> {
    let shutdown = Shutdown::install();
    if cli.print_default_config {
        say_raw!("{EXAMPLE}");
        return Ok(());
    }
    match cli.command.take() {
        None => measure(cli, shutdown).await,
        Some(command) => subcommand(command, cli.config, shutdown).await,
    }
}

/// Runs a subcommand of `acquire`, `config` its `--config`.
async fn subcommand(
    command: Command,
    config: Option<PathBuf>,
    shutdown: Shutdown,
) -> Result<(), AcquireError> {
    match command {
        Command::Indicator {
            count,
            json,
            tare,
            log_dir,
        } => {
            let tare = tare.then_some(log_dir);
            indicator(&config_path(&config), count, json, tare, shutdown).await
        }
        Command::Robot { count, json } => robot(&config_path(&config), count, json, shutdown).await,
        Command::SimRobot {
            egm_target,
            rws_listen,
            rws_version,
            rws_cert,
        } => {
            let config = config.as_deref();
            sim_robot(
                config,
                egm_target,
                rws_listen,
                rws_version,
                rws_cert,
                shutdown,
            )
            .await
        }
        Command::SimIndicator => sim_indicator(config.as_deref(), shutdown).await,
        Command::Generate(what) => cli::generate(<Cli as clap::CommandFactory>::command(), &what)
            .map_err(|e| AcquireError::failed("cannot write the generated file".to_string(), e)),
        Command::ExportRos2 { log, out, force } => export_ros2(&log, &out, force),
        Command::Plan {
            points,
            sim,
            poses,
            export,
            force,
        } => export_plan(
            RunArgs {
                config,
                sim,
                points,
                poses,
                ..RunArgs::default()
            },
            &export,
            force,
        ),
    }
}

/// `acquire plan`: the plan `args` gives, written to `export`.
fn export_plan(args: RunArgs, export: &Path, force: bool) -> Result<(), AcquireError> {
    let inputs: Vec<&Path> = args
        .poses
        .iter()
        .chain(&args.config)
        .map(PathBuf::as_path)
        .collect();
    files::check_outputs(&[("--export", export)], &inputs, force).map_err(AcquireError::bad)?;
    let plan = plan_of(&args)?;
    let text = plan_export::render(&plan, export)?;
    files::write_atomically(export, text.as_bytes()).map_err(|e| {
        AcquireError::failed(format!("--export {}: cannot write", export.display()), e)
    })?;
    say!("wrote {} poses to {}", plan.poses.len(), export.display());
    Ok(())
}

fn main() -> ExitCode {
    let cli: Cli = cli::parse();
    console::set_quiet(cli.verbosity.quiet);
    cli::init_logging(cli.verbosity);
    // One thread carries all of the daemon's I/O (a few hundred events per second); the
    // simulators' timing-critical parts have their own threads.
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            note!("acquire: error: {e}");
            return ExitCode::from(1);
        }
    };
    // A run's standard output is its progress events, best effort like a journal: a
    // finished run must not fail (and be restarted) for them. The subcommands' and
    // --print-default-config's output is their result.
    let result_is_output = cli.command.is_some() || cli.print_default_config;
    let result = rt.block_on(run(cli)).and_then(|()| match result_is_output {
        true => console::stdout_status().map_err(|e| AcquireError::Failed {
            message: e,
            source: None,
        }),
        false => Ok(()),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            note!("acquire: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

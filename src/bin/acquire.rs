//! `acquire`: the acquisition daemon's command line: the measurement run (`--points N`,
//! `--sim`, `--resume FILE`) and the commissioning commands.

use anyhow::Result;
use cablecal_daemon::acquire::commission::{
    read_indicator, read_robot, read_rws_joints, run_sim_indicator, tare_indicator,
};
use cablecal_daemon::acquire::config::{AcquireFile, DEFAULT_PATH, EXAMPLE};
use cablecal_daemon::acquire::start::{RunArgs, StartError, acquire};
use cablecal_daemon::sim::robot::run_sim_robot;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(version, about = "Robot calibration data acquisition")]
struct Cli {
    /// Print the documented default configuration and exit.
    #[arg(long)]
    print_default_config: bool,
    /// Configuration file (default /etc/acquire/acquire.toml; with --sim, the built-in
    /// simulated cell's).
    #[arg(short, long, env = "ACQUIRE_CONFIG")]
    config: Option<PathBuf>,
    /// Measure N points (a generated plan of N poses, or the first N of --poses).
    #[arg(short = 'n', long)]
    points: Option<usize>,
    /// Run the whole simulated cell (robot controller and indicator) on loopback.
    #[arg(long)]
    sim: bool,
    /// Poses to measure from a CSV file (joint angles in degrees, one pose per line).
    #[arg(long)]
    poses: Option<PathBuf>,
    /// Output file (default: acq-TIME.mcap in [acquire] output_dir, $STATE_DIRECTORY or ./recordings).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Continue an interrupted run's plan after its last stored point, in a new file of
    /// the same session.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// No progress bar on a terminal.
    #[arg(long)]
    no_progress: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Read the drawstring indicator N times and print each reading, then a summary.
    Indicator {
        #[arg(long, default_value = DEFAULT_PATH)]
        config: PathBuf,
        #[arg(long, default_value_t = 10)]
        count: u64,
        /// Print readings as JSON lines (the summary goes to standard error).
        #[arg(long)]
        json: bool,
        /// Send the configured tare (zero) command instead of reading.
        #[arg(long)]
        tare: bool,
    },
    /// Listen to the robot's EGM stream and print joint readings, then a summary.
    Robot {
        #[arg(long, default_value = DEFAULT_PATH)]
        config: PathBuf,
        #[arg(long, default_value_t = 250)]
        count: u64,
        /// Print readings as JSON lines (the summary goes to standard error).
        #[arg(long)]
        json: bool,
    },
    /// Run the simulated robot controller (its EGM stream) standalone on loopback.
    SimRobot {
        #[arg(long)]
        config: Option<PathBuf>,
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
    SimIndicator {
        /// Configuration whose [indicator] table sets the register map (default: built in).
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

/// The run finished but some poses could not be measured (exit code 3).
#[derive(Debug, thiserror::Error)]
#[error("{0} poses could not be measured (see the log's /robot/step given_up events)")]
struct PosesFailed(usize);

/// Bad configuration or usage (exit code 2), as opposed to a device or runtime failure (1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct BadInput(String);

fn load_indicator(path: &std::path::Path) -> Result<drawstring::IndicatorConfig> {
    let origin = path.display().to_string();
    let file = AcquireFile::load(path).map_err(|e| BadInput(e.to_string()))?;
    Ok(file
        .indicator(&origin)
        .map_err(|e| BadInput(e.to_string()))?)
}

/// The closing summary: on standard error when standard output carries JSON lines.
fn print_summary(json: bool, text: &str) {
    if json {
        eprintln!("{text}");
    } else {
        println!("{text}");
    }
}

async fn shutdown_signal() {
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term => {}
    }
}

async fn run(cli: Cli) -> Result<()> {
    if cli.print_default_config {
        print!("{EXAMPLE}");
        return Ok(());
    }
    match cli.command {
        None => {
            let args = RunArgs {
                config: cli.config,
                sim: cli.sim,
                points: cli.points,
                poses: cli.poses,
                output: cli.output,
                resume: cli.resume,
                progress: !cli.no_progress,
            };
            let summary = acquire(args, shutdown_signal()).await?;
            let files: Vec<String> = summary
                .files
                .iter()
                .map(|f| f.display().to_string())
                .collect();
            eprintln!(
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
            if summary.poses_failed > 0 {
                return Err(PosesFailed(summary.poses_failed).into());
            }
            Ok(())
        }
        Some(Command::Indicator {
            config,
            count,
            json,
            tare,
        }) => {
            let cfg = load_indicator(&config)?;
            if tare {
                tare_indicator(cfg).await?;
                println!("tare command sent");
                return Ok(());
            }
            let mut out = std::io::stdout();
            let summary = read_indicator(cfg, count, json, &mut out, shutdown_signal()).await?;
            print_summary(json, &summary.describe());
            Ok(())
        }
        Some(Command::Robot {
            config,
            count,
            json,
        }) => {
            let origin = config.display().to_string();
            let file = AcquireFile::load(&config).map_err(|e| BadInput(e.to_string()))?;
            let cfg = file.robot(&origin).map_err(|e| BadInput(e.to_string()))?;
            if cfg.rws_url.is_some() {
                let password = cfg.rws_password.read().map_err(BadInput)?;
                let q = read_rws_joints(&cfg, &password).await?;
                let text = format!(
                    "RWS joint target: [{}] deg",
                    q.iter()
                        .map(|v| format!("{v:.4}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                print_summary(json, &text);
            }
            let mut out = std::io::stdout();
            let summary = read_robot(&cfg, count, json, &mut out, shutdown_signal()).await?;
            print_summary(json, &summary.describe());
            Ok(())
        }
        Some(Command::SimRobot {
            config,
            egm_target,
            rws_listen,
            rws_version,
            rws_cert,
        }) => {
            let version = abb_rws::version::Version::from_number(rws_version)
                .ok_or_else(|| BadInput(format!("--rws-version {rws_version}: 1 or 2")))?;
            let cert_path = rws_cert.unwrap_or_else(|| {
                std::env::temp_dir().join(format!("acquire-sim-rws-{}.pem", std::process::id()))
            });
            let rws: std::net::SocketAddr =
                match rws_listen.as_deref().unwrap_or("127.0.0.1:0").parse() {
                    Ok(a) => a,
                    Err(_) => {
                        return Err(BadInput(format!(
                            "--rws-listen {rws_listen:?} is not HOST:PORT"
                        ))
                        .into());
                    }
                };
            let target: std::net::SocketAddr = match (egm_target, &config) {
                (Some(t), _) => t
                    .parse()
                    .map_err(|_| BadInput(format!("--egm-target {t:?} is not HOST:PORT")))?,
                (None, Some(p)) => {
                    let file = AcquireFile::load(p).map_err(|e| BadInput(e.to_string()))?;
                    let r = file
                        .robot(&p.display().to_string())
                        .map_err(|e| BadInput(e.to_string()))?;
                    let ip = if r.egm_bind.ip().is_unspecified() {
                        "127.0.0.1".parse()?
                    } else {
                        r.egm_bind.ip()
                    };
                    std::net::SocketAddr::new(ip, r.egm_bind.port())
                }
                (None, None) => "127.0.0.1:6510".parse()?,
            };
            run_sim_robot(
                target,
                Some(rws),
                version,
                |rws| {
                    println!("EGM target: {target}");
                    match rws {
                        Some((url, None)) => println!(
                            "RWS 1.0: {url} (user \"Default User\", password \"robotics\")"
                        ),
                        Some((url, Some(pem))) => match std::fs::write(&cert_path, pem) {
                            Ok(()) => println!(
                                "RWS 2.0: {url} (user \"Default User\", password \"robotics\", certificate {})",
                                cert_path.display()
                            ),
                            Err(e) => eprintln!(
                                "acquire: error: cannot write {}: {e}",
                                cert_path.display()
                            ),
                        },
                        None => {}
                    }
                    let _ = std::io::Write::flush(&mut std::io::stdout());
                },
                shutdown_signal(),
            )
            .await
        }
        Some(Command::SimIndicator { config }) => {
            let cfg = match &config {
                Some(p) => load_indicator(p)?,
                None => {
                    let file = AcquireFile::parse(EXAMPLE, "built-in example")
                        .map_err(|e| BadInput(e.to_string()))?;
                    file.indicator("built-in example")
                        .map_err(|e| BadInput(e.to_string()))?
                }
            };
            let dir = std::env::temp_dir().join(format!("acquire-sim-{}", std::process::id()));
            std::fs::create_dir_all(&dir)?;
            let result = run_sim_indicator(
                cfg,
                &dir,
                |path| {
                    println!("{}", path.display());
                    let _ = std::io::Write::flush(&mut std::io::stdout());
                },
                shutdown_signal(),
            )
            .await;
            let _ = std::fs::remove_dir_all(&dir);
            result
        }
    }
}

/// Logs go to journald when systemd connected standard error to the journal, else to the
/// terminal; `RUST_LOG` sets the level (default info).
fn init_logging() {
    use tracing_subscriber::prelude::*;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let journald = std::env::var_os("JOURNAL_STREAM").and_then(|_| tracing_journald::layer().ok());
    let fmt = journald.is_none().then(|| {
        tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_target(false)
    });
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(journald)
        .with(fmt)
        .try_init();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
    // One thread carries all of the daemon's I/O (a few hundred events per second); the
    // simulators' timing-critical parts have their own threads.
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("acquire: error: {e}");
            return ExitCode::from(1);
        }
    };
    match rt.block_on(run(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("acquire: error: {e:#}");
            if e.downcast_ref::<BadInput>().is_some() {
                ExitCode::from(2)
            } else if let Some(s) = e.downcast_ref::<StartError>() {
                ExitCode::from(s.exit_code())
            } else if e.downcast_ref::<PosesFailed>().is_some() {
                ExitCode::from(3)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

//! `acquire`: the acquisition daemon's command line. This build has the indicator's
//! commissioning commands; the measurement run itself (`--points`) is not built yet.

use anyhow::Result;
use cablecal::acquire::commission::{read_indicator, run_sim_indicator, tare_indicator};
use cablecal::acquire::config::{AcquireFile, DEFAULT_PATH, EXAMPLE};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(version, about = "Robot calibration data acquisition")]
struct Cli {
    /// Print the documented default configuration and exit.
    #[arg(long)]
    print_default_config: bool,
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
    /// Run the simulated indicator standalone and print its serial port's path.
    SimIndicator {
        /// Configuration whose [indicator] table sets the register map (default: built in).
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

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
        None => Err(BadInput(
            "the measurement run (--points) is not built yet; use a subcommand (see --help)".into(),
        )
        .into()),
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
            if json {
                eprintln!("{}", summary.describe());
            } else {
                println!("{}", summary.describe());
            }
            Ok(())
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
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
            } else {
                ExitCode::from(1)
            }
        }
    }
}

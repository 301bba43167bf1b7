//! What the command lines of both binaries share: how much they say (`-q`, `-v`,
//! `RUST_LOG`), when they colour it (a terminal, and no `NO_COLOR`), and the files a package
//! installs beside them (shell completions and man pages, made from the same clap
//! definitions as `--help`, so they cannot drift from it).

use std::ffi::OsString;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// `-q` and `-v`, accepted before or after a subcommand.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct Verbosity {
    /// Only errors and results: no progress, notes or warnings on standard error.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// More detail: one line per fold (calibrate), debug logs, -vv trace logs; without -q
    /// or -v, RUST_LOG sets the log filter.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
}

impl Verbosity {
    /// Whether `-q` or `-v` was given (they win over `RUST_LOG`).
    pub fn given(self) -> bool {
        self.quiet || self.verbose > 0
    }

    /// The log filter of `-q` and `-v`; without either, info (or `RUST_LOG`).
    pub fn default_filter(self) -> &'static str {
        match (self.quiet, self.verbose) {
            (true, _) => "error",
            (false, 0) => "info",
            (false, 1) => "debug",
            (false, _) => "trace",
        }
    }
}

/// Whether to colour a stream: only a terminal, and never when `NO_COLOR` is set to
/// anything but the empty string (the no-color.org convention).
pub fn colour(is_terminal: bool, no_color: Option<OsString>) -> bool {
    is_terminal && no_color.is_none_or(|v| v.is_empty())
}

/// Whether standard error gets colour, by [`colour`].
pub fn stderr_colour() -> bool {
    colour(
        std::io::IsTerminal::is_terminal(&std::io::stderr()),
        std::env::var_os("NO_COLOR"),
    )
}

/// Logs go to journald when systemd connected standard error to the journal, else to
/// standard error; `-q` (errors) or `-v` (debug, trace) set the filter, else `RUST_LOG`,
/// else info.
pub fn init_logging(verbosity: Verbosity) {
    use tracing_subscriber::prelude::*;
    let from_flags = || tracing_subscriber::EnvFilter::new(verbosity.default_filter());
    let filter = match verbosity.given() {
        true => from_flags(),
        false => {
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| from_flags())
        }
    };
    let journald = std::env::var_os("JOURNAL_STREAM").and_then(|_| tracing_journald::layer().ok());
    let fmt = journald.is_none().then(|| {
        tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_target(false)
            // Colour only on a terminal and without NO_COLOR; a file, pipe or journal
            // gets plain text.
            .with_ansi(stderr_colour())
            // A broken standard error is not worth a panic of the diagnostics.
            .log_internal_errors(false)
    });
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(journald)
        .with(fmt)
        .try_init();
}

/// Parses the command line, with clap's own colour (help, errors) as [`stderr_colour`]
/// decides.
pub fn parse<T: clap::Parser>() -> T {
    let colour = match stderr_colour() {
        true => clap::ColorChoice::Auto,
        false => clap::ColorChoice::Never,
    };
    let matches = T::command().color(colour).get_matches();
    T::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

/// The subcommands that write the files a package installs.
#[derive(Debug, clap::Subcommand)]
pub enum Generate {
    /// Print the shell completion script for SHELL (bash, zsh, fish, elvish, powershell).
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Write the man pages (this command's and one per subcommand) into DIR.
    Man {
        /// The directory to write NAME.1 files into (created if missing).
        dir: PathBuf,
    },
}

/// Carries out `what` for the command `cmd` (the binary's full clap definition).
pub fn generate(mut cmd: clap::Command, what: &Generate) -> std::io::Result<()> {
    match what {
        Generate::Completions { shell } => {
            let name = cmd.get_name().to_string();
            let mut out = Vec::new();
            clap_complete::generate(*shell, &mut cmd, name, &mut out);
            std::io::stdout().write_all(&out)
        }
        Generate::Man { dir } => write_man_pages(cmd, dir).map(|_| ()),
    }
}

/// Writes `NAME.1` for `cmd` and `NAME-SUB.1` for each visible subcommand into `dir`;
/// returns the files written.
pub fn write_man_pages(cmd: clap::Command, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut cmd = cmd;
    cmd.build();
    let name = cmd.get_name().to_string();
    let mut written = vec![write_page(&cmd, &name, dir)?];
    let pages = cmd
        .get_subcommands()
        .filter(|s| !s.is_hide_set() && s.get_name() != "help");
    for sub in pages {
        let sub_name = format!("{name}-{}", sub.get_name());
        let sub = sub.clone().name(sub_name.clone());
        written.push(write_page(&sub, &sub_name, dir)?);
    }
    Ok(written)
}

fn write_page(cmd: &clap::Command, name: &str, dir: &Path) -> std::io::Result<PathBuf> {
    let mut page = Vec::new();
    clap_mangen::Man::new(cmd.clone()).render(&mut page)?;
    let path = dir.join(format!("{name}.1"));
    std::fs::write(&path, page)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_only_on_a_terminal_and_never_with_no_color() {
        assert!(colour(true, None));
        assert!(colour(true, Some(OsString::new())));
        assert!(!colour(true, Some("1".into())));
        assert!(!colour(false, None));
    }

    #[test]
    fn quiet_and_verbose_set_the_default_filter() {
        let v = |quiet, verbose| Verbosity { quiet, verbose }.default_filter();
        assert_eq!((v(false, 0), v(true, 0)), ("info", "error"));
        assert_eq!((v(false, 1), v(false, 5)), ("debug", "trace"));
    }
}

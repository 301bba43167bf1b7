//! Output of the two binaries that survives a broken stream: a write to a closed pipe or a
//! full device is never a panic. Standard error is best effort; standard output carries
//! results (`--json`, the compensation CSV), so its first failure other than a closed pipe
//! is kept, and [`stdout_status`] at the end of a run makes it exit 1 with the error named.
//! The macros are exported at the crate root.

use std::io::Write as _;

/// The first failed write to standard output that was not a closed pipe.
static STDOUT_FAILED: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// Keeps `r`, a write to standard output, if it failed for another reason than a closed
/// pipe (whose reader wanted no more).
pub fn record_stdout(r: std::io::Result<()>) {
    if let Err(e) = r
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        let _ = STDOUT_FAILED.set(e.to_string());
    }
}

/// Flushes standard output; the first write that failed (a full disk, an I/O error), if
/// any, as the error to end the run with.
pub fn stdout_status() -> Result<(), String> {
    record_stdout(std::io::stdout().flush());
    match STDOUT_FAILED.get() {
        Some(e) => Err(format!("cannot write standard output: {e}")),
        None => Ok(()),
    }
}

/// Set by `-q`: notes, warnings and progress are not written.
static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Turns notes, warnings and progress on standard error off (`-q`).
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, std::sync::atomic::Ordering::Relaxed);
}

/// Whether `-q` was given.
pub fn quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

/// A note or warning on standard error, as [`note!`] writes it, unless `-q` was given.
#[macro_export]
macro_rules! tell {
    ($($arg:tt)*) => {{
        if !$crate::console::quiet() {
            $crate::note!($($arg)*);
        }
    }};
}

/// Writes to standard error, ignoring a broken stream: a closed journal or `2>/dev/full`
/// must not turn a finished run into a crash (and systemd into re-running it).
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// Writes a line to standard output, ignoring a closed pipe (other failures: see
/// [`stdout_status`]).
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        $crate::console::record_stdout(writeln!(std::io::stdout(), $($arg)*));
    }};
}

/// Writes to standard output without a newline, as [`say!`] does.
#[macro_export]
macro_rules! say_raw {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        $crate::console::record_stdout(write!(std::io::stdout(), $($arg)*));
    }};
}

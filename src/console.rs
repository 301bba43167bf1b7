//! Output of the two binaries that survives a broken stream: a write to a closed pipe or a
//! full device is dropped, never a panic. Included by each binary (`#[macro_use]`).

/// Writes to standard error, ignoring a broken stream: a closed journal or `2>/dev/full`
/// must not turn a finished run into a crash (and systemd into re-running it).
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// Writes a line to standard output, ignoring a closed pipe.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// Writes to standard output without a newline, ignoring a closed pipe.
macro_rules! say_raw {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

//! The one error type of `calibrate` and `calibrate compensate`: what went wrong, with the
//! error that caused it kept as its source, and the exit code it earns: 2 for bad input or
//! usage (a file, an option or a combination the run cannot honour), 1 for a failure of
//! the run itself (an output that cannot be written, a report that cannot be drawn).

use cablecal_core::calib::pipeline::CalibError;
use cablecal_core::compensate::targets::TargetError;
use cablecal_core::input::InputError;
use cablecal_model::robot::RobotFileError;

/// A boxed error of a report writer (plots, scene, per-point CSV).
type Cause = Box<dyn std::error::Error + Send + Sync>;

#[derive(Debug, thiserror::Error)]
pub(crate) enum Error {
    /// Options, or options and inputs, that do not go together.
    #[error("{0}")]
    Usage(String),
    /// A file named on the command line that cannot be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// An input that cannot be used (it names its file and line).
    #[error(transparent)]
    Input(#[from] InputError),
    /// A robot file that cannot be used.
    #[error(transparent)]
    Robot(#[from] RobotFileError),
    /// A target file of `compensate` that cannot be used.
    #[error(transparent)]
    Targets(#[from] TargetError),
    /// A calibration that cannot be made from these inputs and settings.
    #[error(transparent)]
    Calibration(#[from] CalibError),
    /// A URDF template (or a RAPID module to write) that does not fit the robot.
    #[error("{path}: {source}")]
    Unfit {
        path: String,
        #[source]
        source: Cause,
    },
    /// An output file or directory that cannot be written.
    #[error("{path}: cannot {what}: {source}")]
    Write {
        path: String,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// A report that cannot be made.
    #[error("{what}: {source}")]
    Report {
        what: &'static str,
        #[source]
        source: Cause,
    },
    /// Standard output that was closed or failed.
    #[error("{0}")]
    Stdout(String),
}

impl Error {
    /// The process exit code of this error.
    pub(crate) fn exit_code(&self) -> u8 {
        match self {
            Error::Usage(_)
            | Error::Read { .. }
            | Error::Input(_)
            | Error::Robot(_)
            | Error::Targets(_)
            | Error::Calibration(_)
            | Error::Unfit { .. } => 2,
            Error::Write { .. } | Error::Report { .. } | Error::Stdout(_) => 1,
        }
    }

    /// A file that cannot be read.
    pub(crate) fn read(path: &std::path::Path, source: std::io::Error) -> Error {
        Error::Read {
            path: path.display().to_string(),
            source,
        }
    }

    /// An output that cannot be written (`what`: "write", "create").
    pub(crate) fn write(
        path: &std::path::Path,
        what: &'static str,
        source: std::io::Error,
    ) -> Error {
        Error::Write {
            path: path.display().to_string(),
            what,
            source,
        }
    }

    /// A report part that cannot be made.
    pub(crate) fn report(what: &'static str, source: impl Into<Cause>) -> Error {
        Error::Report {
            what,
            source: source.into(),
        }
    }
}

impl From<serde_json::Error> for Error {
    fn from(e: serde_json::Error) -> Error {
        Error::report("the JSON document", e)
    }
}

/// A usage error.
pub(crate) fn bad(msg: impl Into<String>) -> Error {
    Error::Usage(msg.into())
}

pub(crate) type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn bad_input_exits_2_failures_1_and_sources_are_kept() {
        let missing = || std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let read = Error::read("robot.toml".as_ref(), missing());
        assert_eq!(read.exit_code(), 2);
        assert_eq!(read.to_string(), "robot.toml: cannot read: no such file");
        assert!(read.source().is_some());
        let write = Error::write("out.toml".as_ref(), "write", missing());
        assert_eq!(write.exit_code(), 1);
        assert_eq!(write.to_string(), "out.toml: cannot write: no such file");
        assert!(write.source().is_some());
        assert_eq!(bad("no").exit_code(), 2);
        assert_eq!(Error::Stdout("closed".into()).exit_code(), 1);
    }
}

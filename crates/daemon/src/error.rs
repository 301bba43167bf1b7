//! The errors of the acquisition side: [`AcquireError`], the one error of every `acquire`
//! command, with the exit code of each kind (systemd's
//! restart policy tells a run worth restarting, 1, from one that would fail again the same
//! way: 2 bad input, 3 poses not measured, 4 a device missing); and [`KeyError`], a
//! configuration value refused.

/// Any error, kept as the source of an [`AcquireError`].
pub type Source = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Why a command of `acquire` did not succeed. The message says what and where (file,
/// key, device); the source, where there is one, is the underlying error.
#[derive(Debug, thiserror::Error)]
pub enum AcquireError {
    /// Bad configuration, arguments or input files (exit 2).
    #[error("{message}")]
    BadInput {
        message: String,
        #[source]
        source: Option<Source>,
    },
    /// A device is missing or does not answer (exit 4).
    #[error("{message}")]
    Device {
        message: String,
        #[source]
        source: Option<Source>,
    },
    /// The run finished, but these many poses could not be measured (exit 3).
    #[error("{0} poses could not be measured (see the log's /robot/step given_up events)")]
    PosesFailed(usize),
    /// Anything else (exit 1): transient, worth a restart.
    #[error("{message}")]
    Failed {
        message: String,
        #[source]
        source: Option<Source>,
    },
}

impl AcquireError {
    /// The process exit code of this kind of failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            AcquireError::BadInput { .. } => 2,
            AcquireError::PosesFailed(_) => 3,
            AcquireError::Device { .. } => 4,
            AcquireError::Failed { .. } => 1,
        }
    }

    /// Bad input, told by `message` (which names the file, key or flag).
    pub fn bad(message: impl std::fmt::Display) -> Self {
        AcquireError::BadInput {
            message: message.to_string(),
            source: None,
        }
    }

    /// Bad input caused by `source`; the message is `context: source`.
    pub fn bad_because(context: impl std::fmt::Display, source: impl Into<Source>) -> Self {
        let source = source.into();
        AcquireError::BadInput {
            message: format!("{context}: {source}"),
            source: Some(source),
        }
    }

    /// A device fault caused by `source`; the message is `context: source`.
    pub fn device(context: impl std::fmt::Display, source: impl Into<Source>) -> Self {
        let source = source.into();
        AcquireError::Device {
            message: format!("{context}: {source}"),
            source: Some(source),
        }
    }

    /// A failure caused by `source`; the message is `context: source`.
    pub fn failed(context: impl std::fmt::Display, source: impl Into<Source>) -> Self {
        let source = source.into();
        AcquireError::Failed {
            message: format!("{context}: {source}"),
            source: Some(source),
        }
    }
}

impl AcquireError {
    /// A failure (exit 1) whose message is that of `source`.
    pub fn other(source: impl Into<Source>) -> Self {
        let source = source.into();
        AcquireError::Failed {
            message: source.to_string(),
            source: Some(source),
        }
    }

    /// A failure (exit 1) told by `message` alone.
    pub fn message(message: impl std::fmt::Display) -> Self {
        AcquireError::Failed {
            message: message.to_string(),
            source: None,
        }
    }
}

impl From<std::io::Error> for AcquireError {
    fn from(e: std::io::Error) -> Self {
        AcquireError::Failed {
            message: e.to_string(),
            source: Some(Box::new(e)),
        }
    }
}

impl From<cablecal_log::recorder::RecordError> for AcquireError {
    fn from(e: cablecal_log::recorder::RecordError) -> Self {
        AcquireError::Failed {
            message: e.to_string(),
            source: Some(Box::new(e)),
        }
    }
}

/// A configuration value refused: the message names the table and the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct KeyError(pub String);

impl From<String> for KeyError {
    fn from(message: String) -> Self {
        KeyError(message)
    }
}

impl From<&str> for KeyError {
    fn from(message: &str) -> Self {
        KeyError(message.to_string())
    }
}

/// `v` must lie in `lo..=hi` (and be finite); the error names the key and the bounds.
pub fn within(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), KeyError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(format!("{key}: {v} is outside {lo} to {hi}").into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_has_its_exit_code_and_keeps_its_source() {
        let io = || std::io::Error::other("gone");
        assert_eq!(AcquireError::bad("x").exit_code(), 2);
        assert_eq!(AcquireError::PosesFailed(1).exit_code(), 3);
        assert_eq!(AcquireError::device("port", io()).exit_code(), 4);
        let e = AcquireError::failed("write", io());
        assert_eq!(e.exit_code(), 1);
        assert_eq!(e.to_string(), "write: gone");
        assert_eq!(std::error::Error::source(&e).unwrap().to_string(), "gone");
    }
}

//! The daemon's TOML configuration file. Each table belongs to one device; unknown keys
//! and tables are refused by name.

use drawstring::{IndicatorConfig, IndicatorFile};
use serde::Deserialize;
use std::path::Path;

/// The built-in example configuration (`config/acquire.example.toml`).
pub const EXAMPLE: &str = include_str!("../../config/acquire.example.toml");

/// Default path of the configuration file.
pub const DEFAULT_PATH: &str = "/etc/acquire/acquire.toml";

/// The file as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcquireFile {
    pub indicator: Option<IndicatorFile>,
}

/// A configuration problem: names the file and the key.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ConfigFileError {
    pub file: String,
    pub message: String,
}

impl AcquireFile {
    /// Reads and parses a configuration file.
    pub fn load(path: &Path) -> Result<AcquireFile, ConfigFileError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigFileError {
            file: file.clone(),
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, &file)
    }

    pub fn parse(text: &str, origin: &str) -> Result<AcquireFile, ConfigFileError> {
        toml::from_str(text).map_err(|e| ConfigFileError {
            file: origin.to_string(),
            message: e.to_string().trim_end().replace('\n', " "),
        })
    }

    /// The validated `[indicator]` table.
    pub fn indicator(&self, origin: &str) -> Result<IndicatorConfig, ConfigFileError> {
        let table = self.indicator.as_ref().ok_or_else(|| ConfigFileError {
            file: origin.to_string(),
            message: "no [indicator] table".into(),
        })?;
        table.validate().map_err(|e| ConfigFileError {
            file: origin.to_string(),
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_example_file_parses_and_validates() {
        let f = AcquireFile::parse(EXAMPLE, "example").unwrap();
        let c = f.indicator("example").unwrap();
        assert_eq!((c.baud, c.slave_id, c.scale), (9600, 1, 0.01));
    }

    #[test]
    fn errors_name_file_and_key() {
        let e = AcquireFile::parse("[indicator]\nport = \"/dev/x\"\ntype = \"u64\"\n", "a.toml")
            .unwrap()
            .indicator("a.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.toml") && e.contains("type"), "{e}");
        let e = AcquireFile::parse("[indicatr]\n", "b.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("b.toml") && e.contains("indicatr"), "{e}");
    }
}

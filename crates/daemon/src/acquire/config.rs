//! The daemon's TOML configuration file. Each table belongs to one device; unknown keys
//! and tables are refused by name.

use crate::error::KeyError;
use drawstring::{IndicatorConfig, IndicatorFile};
use serde::Deserialize;
use std::net::{IpAddr, SocketAddr};
use std::path::Path;

/// The built-in example configuration (`config/acquire.example.toml`).
pub const EXAMPLE: &str = include_str!("../../../../config/acquire.example.toml");

/// The simulated cell's configuration (`config/sim.toml`), used by `acquire --sim`.
pub const SIM: &str = include_str!("../../../../config/sim.toml");

/// Default path of the configuration file.
pub const DEFAULT_PATH: &str = "/etc/acquire/acquire.toml";

/// The file as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcquireFile {
    pub indicator: Option<IndicatorFile>,
    pub robot: Option<RobotTable>,
    pub acquire: Option<super::settings::AcquireTable>,
    pub plan: Option<super::settings::PlanTable>,
    pub sim: Option<crate::sim::options::SimTable>,
}

/// The `[robot]` table as written (contract keys).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTable {
    pub egm_bind: Option<String>,
    pub controller: Option<String>,
    pub rws_url: Option<String>,
    pub rws_version: Option<u8>,
    pub rws_user: Option<String>,
    pub rws_password_file: Option<String>,
    pub rws_password_env: Option<String>,
    pub rws_ca_file: Option<String>,
    pub rws_accept_invalid_certs: Option<bool>,
}

/// The validated robot connection.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    /// Where the daemon listens for the EGM stream.
    pub egm_bind: SocketAddr,
    /// The only address whose datagrams are accepted.
    pub controller: IpAddr,
    pub rws_url: Option<String>,
    pub rws_version: u8,
    pub rws_user: String,
    /// Where the RWS password comes from (never the command line).
    pub rws_password: PasswordSource,
    /// RWS 2.0 over HTTPS: the controller's certificate (PEM file) to trust, or trust any.
    pub rws_ca_file: Option<String>,
    pub rws_accept_invalid_certs: bool,
}

impl RobotConfig {
    /// Client settings for RWS at `url` with `password`; errors name the key.
    pub fn rws_options(
        &self,
        url: &str,
        password: &str,
    ) -> Result<abb_rws::client::RwsOptions, KeyError> {
        let mut o = abb_rws::client::RwsOptions::new(url, &self.rws_user, password);
        o.version = abb_rws::version::Version::from_number(self.rws_version)
            .ok_or_else(|| format!("[robot] rws_version: {} (1 or 2)", self.rws_version))?;
        if let Some(path) = &self.rws_ca_file {
            o.ca_pem = Some(
                std::fs::read(path)
                    .map_err(|e| format!("[robot] rws_ca_file: cannot read {path}: {e}"))?,
            );
        }
        o.accept_invalid_certs = self.rws_accept_invalid_certs;
        Ok(o)
    }
}

/// Where the RWS password is read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PasswordSource {
    None,
    File(String),
    Env(String),
}

impl PasswordSource {
    /// Reads the password; errors name the key and the file or variable, never the value.
    pub fn read(&self) -> Result<String, KeyError> {
        match self {
            PasswordSource::None => {
                Err("[robot] rws_password_file or rws_password_env is needed with rws_url".into())
            }
            PasswordSource::File(p) => std::fs::read_to_string(p)
                .map(|s| s.trim_end_matches(['\r', '\n']).to_string())
                .map_err(|e| KeyError(format!("[robot] rws_password_file: cannot read {p}: {e}"))),
            PasswordSource::Env(v) => std::env::var(v).map_err(|_| {
                KeyError(format!("[robot] rws_password_env: variable {v} is not set"))
            }),
        }
    }
}

/// Whether an `http(s)://` URL carries `user[:password]@` before its host.
fn has_userinfo(url: &str) -> bool {
    let rest = url.split_once("://").map_or(url, |(_, r)| r);
    let authority = rest.split(['/', '?', '#']).next().unwrap_or("");
    authority.contains('@')
}

/// Checks `[robot] rws_url`: an http(s) URL without user or password, https for RWS 2.0,
/// and for https a way to trust the controller's certificate (`trusted`).
fn check_rws_url(url: &str, rws_version: u8, trusted: bool) -> Result<(), KeyError> {
    if !url.starts_with("http://") && !url.starts_with("https://") {
        return Err(format!("[robot] rws_url: {url:?} is not an http:// or https:// URL").into());
    }
    if has_userinfo(url) {
        return Err(
            "[robot] rws_url: user or password in the URL is refused (they would appear in every log line); use rws_user and rws_password_file"
                .into(),
        );
    }
    if rws_version == 2 && !url.starts_with("https://") {
        return Err(format!(
            "[robot] rws_url: {url:?}: RWS 2.0 (rws_version = 2) is served over https://"
        )
        .into());
    }
    if url.starts_with("https://") && !trusted {
        return Err(format!(
            "[robot] rws_ca_file: needed for {url:?} (the controller's self-signed certificate, PEM), or set rws_accept_invalid_certs = true"
        ).into());
    }
    Ok(())
}

impl RobotTable {
    /// Checks every key; an error names it.
    pub fn validate(&self) -> Result<RobotConfig, KeyError> {
        let bind = self.egm_bind.as_deref().unwrap_or("0.0.0.0:6510");
        let egm_bind: SocketAddr = bind
            .parse()
            .map_err(|_| format!("[robot] egm_bind: {bind:?} is not HOST:PORT"))?;
        let controller = self
            .controller
            .as_deref()
            .ok_or("[robot] controller: missing (the controller's IP address)")?;
        let controller: IpAddr = controller
            .parse()
            .or_else(|_| controller.parse::<SocketAddr>().map(|s| s.ip()))
            .map_err(|_| format!("[robot] controller: {controller:?} is not an IP address"))?;
        let rws_version = self.rws_version.unwrap_or(1);
        if !matches!(rws_version, 1 | 2) {
            return Err(format!("[robot] rws_version: {rws_version} (1 or 2)").into());
        }
        if self.rws_password_file.is_some() && self.rws_password_env.is_some() {
            return Err("[robot] rws_password_file: give it or rws_password_env, not both".into());
        }
        let accept_any = self.rws_accept_invalid_certs.unwrap_or(false);
        if let Some(url) = &self.rws_url {
            check_rws_url(url, rws_version, self.rws_ca_file.is_some() || accept_any)?;
        }
        let rws_password = match (&self.rws_password_file, &self.rws_password_env) {
            (Some(f), _) => PasswordSource::File(f.clone()),
            (None, Some(e)) => PasswordSource::Env(e.clone()),
            (None, None) => PasswordSource::None,
        };
        Ok(RobotConfig {
            egm_bind,
            controller,
            rws_url: self.rws_url.clone(),
            rws_version,
            rws_user: self
                .rws_user
                .clone()
                .unwrap_or_else(|| "Default User".into()),
            rws_password,
            rws_ca_file: self.rws_ca_file.clone(),
            rws_accept_invalid_certs: accept_any,
        })
    }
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

impl AcquireFile {
    /// The validated `[robot]` table.
    pub fn robot(&self, origin: &str) -> Result<RobotConfig, ConfigFileError> {
        let table = self.robot.as_ref().ok_or_else(|| ConfigFileError {
            file: origin.to_string(),
            message: "no [robot] table".into(),
        })?;
        table.validate().map_err(|e| ConfigFileError {
            file: origin.to_string(),
            message: e.0,
        })
    }
}

impl AcquireFile {
    /// The `[acquire]`, `[plan]` and `[sim]` tables (defaults where absent), validated.
    pub fn run_tables(
        &self,
        origin: &str,
    ) -> Result<
        (
            super::settings::AcquireTable,
            super::settings::PlanTable,
            crate::sim::options::SimTable,
        ),
        ConfigFileError,
    > {
        let a = self.acquire.clone().unwrap_or_default();
        let p = self.plan.clone().unwrap_or_default();
        let s = self.sim.clone().unwrap_or_default();
        a.validate()
            .and_then(|_| p.validate())
            .and_then(|_| s.validate())
            .map_err(|e| ConfigFileError {
                file: origin.to_string(),
                message: e.0,
            })?;
        Ok((a, p, s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_example_file_parses_and_validates() {
        let f = AcquireFile::parse(EXAMPLE, "example").unwrap();
        let c = f.indicator("example").unwrap();
        f.run_tables("example").unwrap();
        assert_eq!((c.baud, c.slave_id, c.scale), (9600, 1, 0.01));
    }

    #[test]
    fn the_sim_file_parses_and_validates() {
        let f = AcquireFile::parse(SIM, "sim").unwrap();
        f.indicator("sim").unwrap();
        f.robot("sim").unwrap();
        f.run_tables("sim").unwrap();
        let e = AcquireFile::parse("[acquire]\nwindow_ms = -1\n", "d.toml")
            .unwrap()
            .run_tables("d.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("d.toml") && e.contains("window_ms"), "{e}");
    }

    #[test]
    fn credentials_in_the_rws_url_are_refused() {
        for url in ["http://user:pw@192.168.125.1", "https://admin@host/rw"] {
            let text = format!("[robot]\ncontroller = \"127.0.0.1\"\nrws_url = \"{url}\"\n");
            let e = AcquireFile::parse(&text, "a.toml")
                .unwrap()
                .robot("a.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("rws_url") && !e.contains("pw@"), "{e}");
        }
        assert!(!has_userinfo("http://192.168.125.1/rw/x?a=b@c"));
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
        let e = AcquireFile::parse(
            "[robot]\negm_bind = \"6510\"\ncontroller = \"127.0.0.1\"\n",
            "c.toml",
        )
        .unwrap()
        .robot("c.toml")
        .unwrap_err()
        .to_string();
        assert!(e.contains("egm_bind"), "{e}");
        let r = AcquireFile::parse(EXAMPLE, "example")
            .unwrap()
            .robot("example")
            .unwrap();
        assert_eq!(r.egm_bind.port(), 6510);
    }
}

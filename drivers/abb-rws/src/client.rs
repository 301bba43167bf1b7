//! A client for RWS 1.0 and 2.0 that behaves well toward the controller: one session
//! (Digest or Basic once, then the session cookies; see [`crate::auth`]), at most one
//! request per `min_interval`, a new login when the session has expired (401), a short
//! back-off and retry on 503, and a logout at the end. The password is held only in memory
//! and never printed.

use crate::auth::{Auth, Header, Prepared, Unauthorized};
use crate::resource::{self, ParseError};
use crate::version::Version;
use std::time::Duration;
use tokio::time::Instant;

/// The largest reply body read, bytes: RWS replies are a few kilobytes; a server sending
/// more is not a controller.
pub const MAX_BODY_BYTES: usize = 1 << 20;

/// The body of `resp`, read chunk by chunk and refused beyond `cap` bytes (whatever the
/// declared length).
async fn read_capped(mut resp: reqwest::Response, cap: usize) -> Result<String, String> {
    if resp.content_length().is_some_and(|n| n > cap as u64) {
        return Err(format!("reply body larger than {cap} bytes"));
    }
    let mut body = Vec::new();
    while let Some(chunk) = resp
        .chunk()
        .await
        .map_err(|e| e.without_url().to_string())?
    {
        if body.len() + chunk.len() > cap {
            return Err(format!("reply body larger than {cap} bytes"));
        }
        body.extend_from_slice(&chunk);
    }
    Ok(String::from_utf8_lossy(&body).into_owned())
}

/// The RAPID module that steps through poses (`config/rapid/CalibStep.mod`).
pub const STEP_MODULE: &str = "CalibStep";

/// Settings of the client.
#[derive(Clone)]
pub struct RwsOptions {
    /// e.g. `http://192.168.125.1`
    pub base_url: String,
    pub user: String,
    pub password: String,
    /// Least time between two requests (the controller answers 503 beyond ~20 per second).
    pub min_interval: Duration,
    pub timeout: Duration,
    /// Retries after a 503, each after a longer back-off.
    pub busy_retries: u32,
    pub busy_backoff: Duration,
    pub version: Version,
    /// The controller's own certificate (PEM), trusted for HTTPS (RWS 2.0). Without it, and
    /// without `accept_invalid_certs`, an HTTPS controller is refused.
    pub ca_pem: Option<Vec<u8>>,
    /// Accept any certificate (only when the configuration says so).
    pub accept_invalid_certs: bool,
}

impl std::fmt::Debug for RwsOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RwsOptions")
            .field("base_url", &self.base_url)
            .field("user", &self.user)
            .field("password", &"<hidden>")
            .finish()
    }
}

impl RwsOptions {
    pub fn new(base_url: &str, user: &str, password: &str) -> Self {
        RwsOptions {
            base_url: base_url.trim_end_matches('/').to_string(),
            user: user.to_string(),
            password: password.to_string(),
            min_interval: Duration::from_millis(55),
            timeout: Duration::from_secs(3),
            busy_retries: 3,
            busy_backoff: Duration::from_millis(200),
            version: Version::V1,
            ca_pem: None,
            accept_invalid_certs: false,
        }
    }
}

/// Failures of an RWS call.
#[derive(Debug, thiserror::Error)]
pub enum RwsError {
    #[error("RWS request to {url} failed: {message}")]
    Transport { url: String, message: String },
    #[error("RWS refused the credentials of user {user:?}")]
    Unauthorized { user: String },
    #[error("RWS stayed busy (503) after {retries} retries")]
    Busy { retries: u32 },
    #[error("RWS answered {status} to {path}")]
    Status { status: u16, path: String },
    #[error(transparent)]
    Parse(#[from] ParseError),
    #[error(transparent)]
    Axes(#[from] resource::TooManyAxes),
}

/// What the client has done, for the logs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RwsCounts {
    pub requests: u64,
    pub handshakes: u64,
    pub reauthentications: u64,
    pub busy_backoffs: u64,
    /// Requests whose credentials the controller refused (a wrong password).
    pub refused: u64,
}

/// An RWS 1.0 session.
#[derive(Debug)]
pub struct RwsClient {
    opts: RwsOptions,
    http: reqwest::Client,
    auth: Auth,
    last: Option<Instant>,
    counts: RwsCounts,
}

impl RwsClient {
    pub fn new(opts: RwsOptions) -> Result<RwsClient, RwsError> {
        let fail = |message: String| RwsError::Transport {
            url: opts.base_url.clone(),
            message,
        };
        let mut builder = reqwest::Client::builder()
            .timeout(opts.timeout)
            .danger_accept_invalid_certs(opts.accept_invalid_certs);
        if let Some(pem) = &opts.ca_pem {
            let cert = reqwest::Certificate::from_pem(pem)
                .map_err(|e| fail(format!("the controller certificate is not PEM: {e}")))?;
            builder = builder.add_root_certificate(cert);
        }
        let http = builder.build().map_err(|e| fail(e.to_string()))?;
        Ok(RwsClient {
            auth: Auth::new(opts.version, &opts.user, &opts.password),
            opts,
            http,
            last: None,
            counts: RwsCounts::default(),
        })
    }

    pub fn counts(&self) -> RwsCounts {
        self.counts
    }

    async fn pace(&mut self) {
        if let Some(last) = self.last {
            tokio::time::sleep_until(last + self.opts.min_interval).await;
        }
        self.last = Some(Instant::now());
    }

    fn remember_cookies(&mut self, resp: &reqwest::Response) {
        for v in resp.headers().get_all(reqwest::header::SET_COOKIE) {
            if let Ok(text) = v.to_str() {
                self.auth.remember_cookie(text);
            }
        }
    }

    /// One attempt of a request, authenticated as `auth` says.
    async fn send(
        &mut self,
        method: &reqwest::Method,
        path: &str,
        form: Option<&str>,
    ) -> Result<(reqwest::Response, Prepared), RwsError> {
        self.pace().await;
        let url = format!("{}{}", self.opts.base_url, path);
        let version = self.opts.version;
        let mut req = self.http.request(method.clone(), &url);
        if let Some(accept) = version.accept() {
            req = req.header(reqwest::header::ACCEPT, accept);
        }
        let prepared = self.auth.prepare(method.as_str(), path);
        req = match &prepared.header {
            Some(Header::Cookie(c)) => req.header(reqwest::header::COOKIE, c),
            Some(Header::Authorization(a)) => req.header(reqwest::header::AUTHORIZATION, a),
            None => req,
        };
        if let Some(body) = form {
            req = req
                .header(reqwest::header::CONTENT_TYPE, version.form_type())
                .body(body.to_string());
        }
        self.counts.requests += 1;
        let resp = req.send().await.map_err(|e| RwsError::Transport {
            url,
            message: e.without_url().to_string(),
        })?;
        Ok((resp, prepared))
    }

    /// Sends one request; `path` includes the query. Returns the body of a 2xx reply.
    /// A 401 is answered once with fresh credentials; a 503 is retried after a back-off.
    pub async fn request(
        &mut self,
        method: reqwest::Method,
        path: &str,
        form: Option<&str>,
    ) -> Result<String, RwsError> {
        let mut busy = 0;
        let mut retried = false;
        loop {
            let (resp, prepared) = self.send(&method, path, form).await?;
            let status = resp.status().as_u16();
            if status == 401 {
                let challenge = resp
                    .headers()
                    .get(reqwest::header::WWW_AUTHENTICATE)
                    .and_then(|v| v.to_str().ok());
                match self.auth.unauthorized(&prepared, retried, challenge) {
                    Unauthorized::Retry { reauthentication } => {
                        retried = true;
                        self.counts.reauthentications += u64::from(reauthentication);
                        continue;
                    }
                    Unauthorized::Refused => {
                        self.counts.refused += 1;
                        return Err(RwsError::Unauthorized {
                            user: self.opts.user.clone(),
                        });
                    }
                }
            }
            if status == 503 {
                if busy >= self.opts.busy_retries {
                    return Err(RwsError::Busy { retries: busy });
                }
                busy += 1;
                self.counts.busy_backoffs += 1;
                tokio::time::sleep(self.opts.busy_backoff * busy).await;
                continue;
            }
            if prepared.credentials {
                self.counts.handshakes += 1;
            }
            return self.body(resp, status, path).await;
        }
    }

    /// The body of a reply that was neither 401 nor 503; an error unless 2xx.
    async fn body(
        &mut self,
        resp: reqwest::Response,
        status: u16,
        path: &str,
    ) -> Result<String, RwsError> {
        self.remember_cookies(&resp);
        let url = format!("{}{}", self.opts.base_url, path);
        let body = read_capped(resp, MAX_BODY_BYTES)
            .await
            .map_err(|message| RwsError::Transport { url, message })?;
        if !(200..300).contains(&status) {
            return Err(RwsError::Status {
                status,
                path: path.to_string(),
            });
        }
        Ok(body)
    }

    /// The axes of the joint target, degrees: the robot's six, then the external axes in
    /// use (see [`resource::joint_target`]).
    pub async fn joint_target(&mut self) -> Result<Vec<f64>, RwsError> {
        let body = self
            .request(reqwest::Method::GET, self.opts.version.joint_target(), None)
            .await?;
        Ok(resource::joint_target(&body)?)
    }

    /// RAPID execution state (`running` / `stopped`).
    pub async fn execution_state(&mut self) -> Result<String, RwsError> {
        let body = self
            .request(reqwest::Method::GET, self.opts.version.execution(), None)
            .await?;
        Ok(resource::execution_state(&body)?)
    }

    /// Controller state (`motoron`, …).
    pub async fn ctrl_state(&mut self) -> Result<String, RwsError> {
        let body = self
            .request(reqwest::Method::GET, self.opts.version.ctrl_state(), None)
            .await?;
        Ok(resource::ctrl_state(&body)?)
    }

    /// Reads a RAPID variable of T_ROB1 as a literal.
    pub async fn read_symbol(&mut self, module: &str, name: &str) -> Result<String, RwsError> {
        let path = self.opts.version.symbol_read(module, name);
        let body = self.request(reqwest::Method::GET, &path, None).await?;
        Ok(resource::symbol_value(&body)?)
    }

    /// Writes a RAPID variable of T_ROB1 from a literal; on RWS 2.0 under edit mastership,
    /// held only for the write and released even when the write fails.
    pub async fn write_symbol(
        &mut self,
        module: &str,
        name: &str,
        literal: &str,
    ) -> Result<(), RwsError> {
        let path = self.opts.version.symbol_write(module, name);
        let form = format!("value={}", resource::form_encode(literal));
        let mastership = self.opts.version.mastership();
        if let Some((request, _)) = mastership {
            self.request(reqwest::Method::POST, request, Some(""))
                .await?;
        }
        let written = self
            .request(reqwest::Method::POST, &path, Some(&form))
            .await
            .map(|_| ());
        if let Some((_, release)) = mastership {
            let released = self.request(reqwest::Method::POST, release, Some("")).await;
            if written.is_ok() {
                released?;
            }
        }
        written
    }

    /// Pose stepping with `config/rapid/CalibStep.mod`: writes the target, increments the
    /// command counter and polls (at the client's request pace, at most 10 Hz) until RAPID
    /// reports the same counter as done, bounded by `timeout`. Returns the command number.
    pub async fn move_to(&mut self, joints: &[f64], timeout: Duration) -> Result<u64, RwsError> {
        let parse = |s: &str| {
            s.trim()
                .parse::<f64>()
                .map(|v| v as u64)
                .map_err(|_| ParseError::Field("command".into()))
        };
        let current = parse(&self.read_symbol(STEP_MODULE, "command").await?)?;
        let next = current + 1;
        self.write_symbol(
            STEP_MODULE,
            "target",
            &resource::jointtarget_literal(joints)?,
        )
        .await?;
        self.write_symbol(STEP_MODULE, "command", &next.to_string())
            .await?;
        let deadline = Instant::now() + timeout;
        loop {
            tokio::time::sleep(Duration::from_millis(100)).await;
            let done = parse(&self.read_symbol(STEP_MODULE, "done").await?)?;
            if done == next {
                return Ok(next);
            }
            if Instant::now() >= deadline {
                return Err(RwsError::Status {
                    status: 408,
                    path: format!("{STEP_MODULE}/done after {timeout:?}"),
                });
            }
        }
    }

    /// Ends the session, freeing its slot on the controller.
    pub async fn logout(&mut self) -> Result<(), RwsError> {
        if !self.auth.has_session() {
            return Ok(());
        }
        let r = self
            .request(reqwest::Method::GET, resource::LOGOUT, None)
            .await
            .map(|_| ());
        self.auth.forget_session();
        r
    }
}

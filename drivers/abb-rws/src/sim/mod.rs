//! A simulated RWS server on loopback, version 1.0 (HTTP, digest authentication with the
//! controller's factory account) or 2.0 (HTTPS with a self-signed certificate, basic
//! authentication, the v2.0 media types refused otherwise with 406, RAPID writes only under
//! edit mastership): session cookies (`-http-session-`, `ABBCX`) that expire, the joint
//! target, execution and controller state, RAPID variables, logout, and injectable 503
//! replies. A small hand-written HTTP/1.1 server (Content-Length bodies, keep-alive) is
//! enough here and lets the tests control every reply.

use crate::digest::{Challenge, verify};
use crate::resource::form_decode;
use crate::version::{Version, basic_auth};
use http::{Request, read_request, response};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt, BufReader};
use tokio::net::TcpListener;

mod http;
mod tls;

/// Joint angles (degrees) the server reports, supplied by the simulated controller.
pub type JointsFn = Arc<dyn Fn() -> [f64; 6] + Send + Sync>;

/// Server behaviour.
#[derive(Clone)]
pub struct RwsSimOptions {
    pub user: String,
    pub password: String,
    /// Sessions unused for this long expire (the next request gets 401).
    pub session_ttl: Duration,
    pub joints: JointsFn,
    /// 2.0 serves HTTPS with a self-signed certificate.
    pub version: Version,
}

impl std::fmt::Debug for RwsSimOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RwsSimOptions")
            .field("user", &self.user)
            .field("session_ttl", &self.session_ttl)
            .finish()
    }
}

impl Default for RwsSimOptions {
    fn default() -> Self {
        RwsSimOptions {
            user: "Default User".into(),
            password: "robotics".into(),
            session_ttl: Duration::from_secs(300),
            joints: Arc::new(|| [0.0; 6]),
            version: Version::V1,
        }
    }
}

/// What the server has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RwsSimCounts {
    pub requests: u64,
    /// Successful digest authentications (new sessions).
    pub handshakes: u64,
    pub challenges: u64,
    pub logouts: u64,
    pub busy_replies: u64,
    /// Edit mastership requests granted (RWS 2.0).
    pub mastership_requests: u64,
    /// Requests refused for their media type (406) or for lacking mastership (403).
    pub refused: u64,
}

#[derive(Default)]
struct State {
    nonce: u64,
    challenge: Option<Challenge>,
    sessions: HashMap<String, Instant>,
    symbols: HashMap<String, String>,
    counts: RwsSimCounts,
    busy_next: u32,
    /// The session holding edit mastership (RWS 2.0).
    master: Option<String>,
}

/// A running simulated server.
#[derive(Clone)]
pub struct RwsSim {
    addr: SocketAddr,
    cert_pem: Option<String>,
    state: Arc<Mutex<State>>,
    opts: Arc<RwsSimOptions>,
}

impl std::fmt::Debug for RwsSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RwsSim").field("addr", &self.addr).finish()
    }
}

fn state_json(obj: serde_json::Value) -> String {
    serde_json::json!({"_links": {"base": {"href": "/rw/"}}, "_embedded": {"_state": [obj]}})
        .to_string()
}

impl RwsSim {
    /// Starts the server on `bind` (use port 0 for a free one).
    pub async fn start(bind: SocketAddr, opts: RwsSimOptions) -> std::io::Result<RwsSim> {
        let listener = TcpListener::bind(bind).await?;
        let tls = match opts.version {
            Version::V1 => None,
            Version::V2 => Some(tls::self_signed()?),
        };
        let sim = RwsSim {
            addr: listener.local_addr()?,
            cert_pem: tls.as_ref().map(|(_, pem)| pem.clone()),
            state: Arc::new(Mutex::new(State::default())),
            opts: Arc::new(opts),
        };
        let server = sim.clone();
        let acceptor = tls.map(|(a, _)| a);
        tokio::spawn(async move {
            while let Ok((stream, _)) = listener.accept().await {
                let conn = server.clone();
                match &acceptor {
                    None => {
                        tokio::spawn(async move { conn.serve(stream).await });
                    }
                    Some(a) => {
                        let a = a.clone();
                        tokio::spawn(async move {
                            if let Ok(s) = a.accept(stream).await {
                                conn.serve(s).await;
                            }
                        });
                    }
                }
            }
        });
        Ok(sim)
    }

    /// The server's certificate (PEM) when it serves HTTPS (RWS 2.0).
    pub fn cert_pem(&self) -> Option<&str> {
        self.cert_pem.as_deref()
    }

    /// The base URL clients use (`http://` or `https://`).
    pub fn url(&self) -> String {
        match self.opts.version {
            Version::V1 => format!("http://{}", self.addr),
            Version::V2 => format!("https://{}", self.addr),
        }
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn counts(&self) -> RwsSimCounts {
        self.state.lock().map(|s| s.counts).unwrap_or_default()
    }

    /// The next `n` requests are answered 503 Service Unavailable.
    pub fn busy_for(&self, n: u32) {
        if let Ok(mut s) = self.state.lock() {
            s.busy_next = n;
        }
    }

    /// Expires every session now (the next request of each gets 401).
    pub fn expire_sessions(&self) {
        if let Ok(mut s) = self.state.lock() {
            s.sessions.clear();
        }
    }

    /// Value of a RAPID variable (module/name), as written by clients.
    pub fn symbol(&self, module: &str, name: &str) -> Option<String> {
        self.state
            .lock()
            .ok()?
            .symbols
            .get(&format!("{module}/{name}"))
            .cloned()
    }

    /// Sets a RAPID variable as RAPID itself would.
    pub fn set_symbol(&self, module: &str, name: &str, value: &str) {
        if let Ok(mut s) = self.state.lock() {
            s.symbols
                .insert(format!("{module}/{name}"), value.to_string());
        }
    }

    async fn serve<S: AsyncRead + AsyncWrite + Unpin>(self, stream: S) {
        let mut reader = BufReader::new(stream);
        while let Ok(Some(req)) = read_request(&mut reader).await {
            let reply = self.handle(&req);
            if reader.get_mut().write_all(&reply).await.is_err() {
                break;
            }
        }
    }

    fn handle(&self, req: &Request) -> Vec<u8> {
        // Read before taking the state lock: the joints' owner may itself read symbols.
        let joints = (self.opts.joints)();
        let Ok(mut s) = self.state.lock() else {
            return response(500, "Internal Server Error", &[], "");
        };
        s.counts.requests += 1;
        if s.busy_next > 0 {
            s.busy_next -= 1;
            s.counts.busy_replies += 1;
            return response(503, "Service Unavailable", &[], "");
        }
        let v2 = self.opts.version == Version::V2;
        if v2 && !media_types_ok(req) {
            s.counts.refused += 1;
            return response(406, "Not Acceptable", &[], "");
        }
        let (session, extra) = match self.authenticate(&mut s, req) {
            Ok(x) => x,
            Err(reply) => return reply,
        };
        let reply = Reply { v2, extra: &extra };
        route(&mut s, req, &session, &reply, &joints)
    }

    /// A live session cookie, or valid credentials (digest for 1.0, basic for 2.0) that
    /// open a new session. Gives the session id and the headers that set its cookies, or
    /// the 401 reply with the version's challenge.
    fn authenticate(&self, s: &mut State, req: &Request) -> Result<(String, Headers), Vec<u8>> {
        let now = Instant::now();
        let ttl = self.opts.session_ttl;
        let live = req.cookie("-http-session-").filter(|id| {
            s.sessions
                .get(id)
                .is_some_and(|t| now.duration_since(*t) < ttl)
        });
        if let Some(id) = live {
            s.sessions.insert(id.clone(), now);
            return Ok((id, Vec::new()));
        }
        let (user, password) = (&self.opts.user, &self.opts.password);
        let ok = match self.opts.version {
            Version::V2 => req.header("authorization") == Some(basic_auth(user, password).as_str()),
            Version::V1 => match (req.header("authorization"), s.challenge.as_ref()) {
                (Some(a), Some(c)) => verify(a, c, &req.method, user, password),
                _ => false,
            },
        };
        if !ok {
            s.counts.challenges += 1;
            let header = match self.opts.version {
                Version::V2 => "Basic realm=\"validusers@robotwebservices.com\"".to_string(),
                Version::V1 => {
                    s.nonce += 1;
                    let c = Challenge {
                        realm: "validusers@robotwebservices.com".into(),
                        nonce: format!("{:016x}{:08x}", s.nonce, now.elapsed().subsec_nanos()),
                        opaque: Some("799d5".into()),
                        qop_auth: true,
                    };
                    let h = c.header();
                    s.challenge = Some(c);
                    h
                }
            };
            return Err(response(
                401,
                "Unauthorized",
                &[("WWW-Authenticate".into(), header)],
                "",
            ));
        }
        s.counts.handshakes += 1;
        let id = format!("sess{:08}", s.counts.handshakes);
        s.sessions.insert(id.clone(), now);
        let cookies = vec![
            (
                "Set-Cookie".into(),
                format!("-http-session-={id}; Path=/; httponly"),
            ),
            (
                "Set-Cookie".into(),
                format!("ABBCX={}; Path=/", s.counts.handshakes),
            ),
        ];
        Ok((id, cookies))
    }
}

/// Extra reply headers (name, value).
/// How an authenticated request is answered: the version's body shape and the headers
/// (session cookies) every reply carries.
struct Reply<'a> {
    v2: bool,
    extra: &'a Headers,
}

impl Reply<'_> {
    fn status(&self, code: u16, text: &str) -> Vec<u8> {
        response(code, text, self.extra, "")
    }

    fn no_content(&self) -> Vec<u8> {
        self.status(204, "No Content")
    }

    /// A 200 whose body is the version's state document holding `obj`.
    fn state(&self, obj: serde_json::Value) -> Vec<u8> {
        let body = if self.v2 {
            serde_json::json!({"_links": {"base": {"href": "/rw/"}}, "state": [obj]}).to_string()
        } else {
            state_json(obj)
        };
        response(200, "OK", self.extra, &body)
    }
}

/// The joint target resource.
fn joint_target_json(joints: &[f64; 6]) -> serde_json::Value {
    let mut o = serde_json::json!({"_type": "ms-jointtarget", "_title": "ROB_1"});
    for (k, q) in joints.iter().enumerate() {
        o[format!("rax_{}", k + 1)] = serde_json::json!(format!("{q:.6}"));
    }
    for e in ["a", "b", "c", "d", "e", "f"] {
        o[format!("eax_{e}")] = serde_json::json!("9E+09");
    }
    o
}

/// Sets the RAPID symbol `symbol` to the form's `value`.
fn set_symbol(s: &mut State, req: &Request, symbol: Option<String>, reply: &Reply) -> Vec<u8> {
    let value = req
        .body
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == "value")
        .map(|(_, v)| form_decode(v));
    match (value, symbol) {
        (Some(v), Some(key)) => {
            s.symbols.insert(key, v);
            reply.no_content()
        }
        _ => reply.status(400, "Bad Request"),
    }
}

/// Answers an authenticated request of `session`.
fn route(s: &mut State, req: &Request, session: &str, reply: &Reply, joints: &[f64; 6]) -> Vec<u8> {
    let v2 = reply.v2;
    let (path, query) = req.target.split_once('?').unwrap_or((&req.target, ""));
    let ctrl_state = if v2 {
        "/rw/panel/ctrl-state"
    } else {
        "/rw/panel/ctrlstate"
    };
    let symbol = symbol_key(path, v2);
    let master = s.master.as_deref() == Some(session);
    match (req.method.as_str(), path) {
        ("GET", "/logout") => {
            s.sessions.remove(session);
            if master {
                s.master = None;
            }
            s.counts.logouts += 1;
            reply.no_content()
        }
        ("GET", "/rw/motionsystem/mechunits/ROB_1/jointtarget") => {
            reply.state(joint_target_json(joints))
        }
        ("GET", "/rw/rapid/execution") => reply.state(
            serde_json::json!({"_type": "rap-execution", "ctrlexecstate": "running", "cycle": "forever"}),
        ),
        ("GET", p) if p == ctrl_state => reply.state(
            serde_json::json!({"_type": "pnl-ctrlstate", "ctrlstate": "motoron"}),
        ),
        ("POST", "/rw/mastership/edit/request") if v2 => match &s.master {
            Some(m) if m != session => reply.status(409, "Conflict"),
            _ => {
                s.master = Some(session.to_string());
                s.counts.mastership_requests += 1;
                reply.no_content()
            }
        },
        ("POST", "/rw/mastership/edit/release") if v2 => {
            if master {
                s.master = None;
            }
            reply.no_content()
        }
        ("POST", _) if symbol.is_some() && (v2 || query.contains("action=set")) => {
            if v2 && !master {
                s.counts.refused += 1;
                return reply.status(403, "Forbidden");
            }
            set_symbol(s, req, symbol, reply)
        }
        ("GET", _) if symbol.is_some() => match symbol.and_then(|k| s.symbols.get(&k).cloned()) {
            Some(v) => reply.state(serde_json::json!({"_type": "rap-data", "value": v})),
            None => reply.status(400, "Bad Request"),
        },
        _ => reply.status(404, "Not Found"),
    }
}

type Headers = Vec<(String, String)>;

/// RWS 2.0 wants its own media types: HAL JSON v2.0 for reads, v2.0 forms for posts.
fn media_types_ok(req: &Request) -> bool {
    match req.method.as_str() {
        "POST" | "PUT" => {
            req.header("content-type") == Some("application/x-www-form-urlencoded;v=2.0")
        }
        _ => req
            .header("accept")
            .is_some_and(|a| a.contains("application/hal+json;v=2.0")),
    }
}

/// "Module/name" of a RAPID variable path of T_ROB1, in the version's form.
fn symbol_key(path: &str, v2: bool) -> Option<String> {
    let key = if v2 {
        path.strip_prefix("/rw/rapid/symbol/RAPID/T_ROB1/")?
            .strip_suffix("/data")?
    } else {
        path.strip_prefix("/rw/rapid/symbol/data/RAPID/T_ROB1/")?
    };
    (key.split('/').count() == 2).then(|| key.to_string())
}

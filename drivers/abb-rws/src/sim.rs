//! A simulated RWS 1.0 server on loopback: digest authentication with the controller's
//! factory account, session cookies (`-http-session-`, `ABBCX`) that expire, the joint
//! target, execution and controller state, RAPID variables, logout, and injectable 503
//! replies. A small hand-written HTTP/1.1 server (Content-Length bodies, keep-alive) is
//! enough here and lets the tests control every reply.

use crate::digest::{Challenge, verify};
use crate::resource::form_decode;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};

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
}

#[derive(Default)]
struct State {
    nonce: u64,
    challenge: Option<Challenge>,
    sessions: HashMap<String, Instant>,
    symbols: HashMap<String, String>,
    counts: RwsSimCounts,
    busy_next: u32,
}

/// A running simulated server.
#[derive(Clone)]
pub struct RwsSim {
    addr: SocketAddr,
    state: Arc<Mutex<State>>,
    opts: Arc<RwsSimOptions>,
}

impl std::fmt::Debug for RwsSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RwsSim").field("addr", &self.addr).finish()
    }
}

struct Request {
    method: String,
    target: String,
    headers: Vec<(String, String)>,
    body: String,
}

impl Request {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    fn cookie(&self, name: &str) -> Option<String> {
        self.header("cookie")?
            .split(';')
            .filter_map(|c| c.trim().split_once('='))
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v.to_string())
    }
}

async fn read_request(reader: &mut BufReader<TcpStream>) -> std::io::Result<Option<Request>> {
    let mut line = String::new();
    if reader.read_line(&mut line).await? == 0 {
        return Ok(None);
    }
    let mut parts = line.split_whitespace();
    let (Some(method), Some(target)) = (parts.next(), parts.next()) else {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "bad request line",
        ));
    };
    let (method, target) = (method.to_string(), target.to_string());
    let mut headers = Vec::new();
    loop {
        let mut h = String::new();
        if reader.read_line(&mut h).await? == 0 || h == "\r\n" || h == "\n" {
            break;
        }
        if let Some((k, v)) = h.split_once(':') {
            headers.push((k.trim().to_string(), v.trim().to_string()));
        }
    }
    let len: usize = headers
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case("content-length"))
        .and_then(|(_, v)| v.parse().ok())
        .unwrap_or(0)
        .min(1 << 20);
    let mut body = vec![0u8; len];
    reader.read_exact(&mut body).await?;
    Ok(Some(Request {
        method,
        target,
        headers,
        body: String::from_utf8_lossy(&body).into_owned(),
    }))
}

fn response(status: u16, reason: &str, extra: &[(String, String)], body: &str) -> Vec<u8> {
    let mut r = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Length: {}\r\n",
        body.len()
    );
    if !body.is_empty() {
        r.push_str("Content-Type: application/json\r\n");
    }
    for (k, v) in extra {
        r.push_str(&format!("{k}: {v}\r\n"));
    }
    r.push_str("\r\n");
    r.push_str(body);
    r.into_bytes()
}

fn state_json(obj: serde_json::Value) -> String {
    serde_json::json!({"_links": {"base": {"href": "/rw/"}}, "_embedded": {"_state": [obj]}})
        .to_string()
}

impl RwsSim {
    /// Starts the server on `bind` (use port 0 for a free one).
    pub async fn start(bind: SocketAddr, opts: RwsSimOptions) -> std::io::Result<RwsSim> {
        let listener = TcpListener::bind(bind).await?;
        let sim = RwsSim {
            addr: listener.local_addr()?,
            state: Arc::new(Mutex::new(State::default())),
            opts: Arc::new(opts),
        };
        let server = sim.clone();
        tokio::spawn(async move {
            while let Ok((stream, _)) = listener.accept().await {
                let conn = server.clone();
                tokio::spawn(async move { conn.serve(stream).await });
            }
        });
        Ok(sim)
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

    async fn serve(self, stream: TcpStream) {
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
        // Authentication: a live session cookie, or a valid digest answer.
        let mut extra = Vec::new();
        let now = Instant::now();
        let ttl = self.opts.session_ttl;
        let session = req.cookie("-http-session-").filter(|id| {
            s.sessions
                .get(id)
                .is_some_and(|t| now.duration_since(*t) < ttl)
        });
        match session {
            Some(id) => {
                s.sessions.insert(id, now);
            }
            None => {
                let ok = match (req.header("authorization"), s.challenge.as_ref()) {
                    (Some(a), Some(c)) => {
                        verify(a, c, &req.method, &self.opts.user, &self.opts.password)
                    }
                    _ => false,
                };
                if !ok {
                    s.nonce += 1;
                    let c = Challenge {
                        realm: "validusers@robotwebservices.com".into(),
                        nonce: format!("{:016x}{:08x}", s.nonce, now.elapsed().subsec_nanos()),
                        opaque: Some("799d5".into()),
                        qop_auth: true,
                    };
                    let h = c.header();
                    s.challenge = Some(c);
                    s.counts.challenges += 1;
                    return response(401, "Unauthorized", &[("WWW-Authenticate".into(), h)], "");
                }
                s.counts.handshakes += 1;
                let id = format!("sess{:08}", s.counts.handshakes);
                s.sessions.insert(id.clone(), now);
                extra.push((
                    "Set-Cookie".into(),
                    format!("-http-session-={id}; Path=/; httponly"),
                ));
                extra.push((
                    "Set-Cookie".into(),
                    format!("ABBCX={}; Path=/", s.counts.handshakes),
                ));
            }
        }
        let (path, query) = req.target.split_once('?').unwrap_or((&req.target, ""));
        match (req.method.as_str(), path) {
            ("GET", "/logout") => {
                if let Some(id) = req.cookie("-http-session-") {
                    s.sessions.remove(&id);
                }
                s.counts.logouts += 1;
                response(204, "No Content", &extra, "")
            }
            ("GET", "/rw/motionsystem/mechunits/ROB_1/jointtarget") => {
                let mut o = serde_json::json!({"_type": "ms-jointtarget", "_title": "ROB_1"});
                for (k, q) in joints.iter().enumerate() {
                    o[format!("rax_{}", k + 1)] = serde_json::json!(format!("{q:.6}"));
                }
                for e in ["a", "b", "c", "d", "e", "f"] {
                    o[format!("eax_{e}")] = serde_json::json!("9E+09");
                }
                response(200, "OK", &extra, &state_json(o))
            }
            ("GET", "/rw/rapid/execution") => response(
                200,
                "OK",
                &extra,
                &state_json(
                    serde_json::json!({"_type": "rap-execution", "ctrlexecstate": "running", "cycle": "forever"}),
                ),
            ),
            ("GET", "/rw/panel/ctrlstate") => response(
                200,
                "OK",
                &extra,
                &state_json(serde_json::json!({"_type": "pnl-ctrlstate", "ctrlstate": "motoron"})),
            ),
            (method, p) if p.starts_with("/rw/rapid/symbol/data/RAPID/T_ROB1/") => {
                let key = p
                    .trim_start_matches("/rw/rapid/symbol/data/RAPID/T_ROB1/")
                    .to_string();
                if method == "POST" && query.contains("action=set") {
                    let value = req
                        .body
                        .split('&')
                        .filter_map(|kv| kv.split_once('='))
                        .find(|(k, _)| *k == "value")
                        .map(|(_, v)| form_decode(v));
                    match value {
                        Some(v) => {
                            s.symbols.insert(key, v);
                            response(204, "No Content", &extra, "")
                        }
                        None => response(400, "Bad Request", &extra, ""),
                    }
                } else if method == "GET" {
                    match s.symbols.get(&key) {
                        Some(v) => response(
                            200,
                            "OK",
                            &extra,
                            &state_json(serde_json::json!({"_type": "rap-data", "value": v})),
                        ),
                        None => response(400, "Bad Request", &extra, ""),
                    }
                } else {
                    response(405, "Method Not Allowed", &extra, "")
                }
            }
            _ => response(404, "Not Found", &extra, ""),
        }
    }
}

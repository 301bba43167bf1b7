//! HTTP Digest authentication (RFC 2617, MD5, qop "auth") as RWS 1.0 uses it, both sides:
//! parsing a challenge, answering it, and checking an answer. Pure functions.

use md5::{Digest, Md5};

fn md5_hex(s: &str) -> String {
    let d = Md5::digest(s.as_bytes());
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Splits a Digest header's `key=value` list (values quoted or not).
pub fn params(header: &str) -> Vec<(String, String)> {
    let body = header
        .trim()
        .strip_prefix("Digest")
        .unwrap_or(header)
        .trim();
    let mut out = Vec::new();
    let mut rest = body;
    while !rest.is_empty() {
        let Some(eq) = rest.find('=') else { break };
        let key = rest[..eq].trim().trim_start_matches(',').trim().to_string();
        rest = &rest[eq + 1..];
        let value;
        if let Some(r) = rest.strip_prefix('"') {
            let end = r.find('"').unwrap_or(r.len());
            value = r[..end].to_string();
            rest = r.get(end + 1..).unwrap_or("");
        } else {
            let end = rest.find(',').unwrap_or(rest.len());
            value = rest[..end].trim().to_string();
            rest = &rest[end..];
        }
        rest = rest.trim_start().trim_start_matches(',').trim_start();
        out.push((key, value));
    }
    out
}

fn get<'a>(p: &'a [(String, String)], key: &str) -> Option<&'a str> {
    p.iter()
        .find(|(k, _)| k.eq_ignore_ascii_case(key))
        .map(|(_, v)| v.as_str())
}

/// A server's challenge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Challenge {
    pub realm: String,
    pub nonce: String,
    pub opaque: Option<String>,
    pub qop_auth: bool,
}

impl Challenge {
    /// Parses a `WWW-Authenticate: Digest ...` header.
    pub fn parse(header: &str) -> Option<Challenge> {
        if !header.trim_start().starts_with("Digest") {
            return None;
        }
        let p = params(header);
        Some(Challenge {
            realm: get(&p, "realm")?.to_string(),
            nonce: get(&p, "nonce")?.to_string(),
            opaque: get(&p, "opaque").map(str::to_string),
            qop_auth: get(&p, "qop").is_some_and(|q| q.split(',').any(|x| x.trim() == "auth")),
        })
    }

    /// The header value that challenges a client.
    pub fn header(&self) -> String {
        let mut h = format!(
            "Digest realm=\"{}\", qop=\"auth\", nonce=\"{}\"",
            self.realm, self.nonce
        );
        if let Some(o) = &self.opaque {
            h.push_str(&format!(", opaque=\"{o}\""));
        }
        h
    }
}

/// One answer to a challenge: who asks, for which request, with which counter and nonce.
#[derive(Debug, Clone, Copy)]
pub struct Answer<'a> {
    pub user: &'a str,
    pub password: &'a str,
    pub method: &'a str,
    /// Path and query of the request.
    pub uri: &'a str,
    pub nc: u32,
    pub cnonce: &'a str,
}

impl Answer<'_> {
    /// The digest response.
    pub fn response(&self, c: &Challenge) -> String {
        let ha1 = md5_hex(&format!("{}:{}:{}", self.user, c.realm, self.password));
        let ha2 = md5_hex(&format!("{}:{}", self.method, self.uri));
        if c.qop_auth {
            md5_hex(&format!(
                "{ha1}:{}:{:08x}:{}:auth:{ha2}",
                c.nonce, self.nc, self.cnonce
            ))
        } else {
            md5_hex(&format!("{ha1}:{}:{ha2}", c.nonce))
        }
    }

    /// The `Authorization` header value.
    pub fn header(&self, c: &Challenge) -> String {
        let mut h = format!(
            "Digest username=\"{}\", realm=\"{}\", nonce=\"{}\", uri=\"{}\", response=\"{}\"",
            self.user,
            c.realm,
            c.nonce,
            self.uri,
            self.response(c)
        );
        if c.qop_auth {
            h.push_str(&format!(
                ", qop=auth, nc={:08x}, cnonce=\"{}\"",
                self.nc, self.cnonce
            ));
        }
        if let Some(o) = &c.opaque {
            h.push_str(&format!(", opaque=\"{o}\""));
        }
        h
    }
}

/// Server side: whether `header` is a valid answer to `c` for `method` by `user`/`password`.
pub fn verify(header: &str, c: &Challenge, method: &str, user: &str, password: &str) -> bool {
    let p = params(header);
    let (Some(u), Some(uri), Some(resp), Some(nonce)) = (
        get(&p, "username"),
        get(&p, "uri"),
        get(&p, "response"),
        get(&p, "nonce"),
    ) else {
        return false;
    };
    if u != user || nonce != c.nonce {
        return false;
    }
    let nc = get(&p, "nc")
        .and_then(|n| u32::from_str_radix(n, 16).ok())
        .unwrap_or(0);
    let cnonce = get(&p, "cnonce").unwrap_or("");
    let answer = Answer {
        user,
        password,
        method,
        uri,
        nc,
        cnonce,
    };
    answer.response(c) == resp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc2617_example() {
        // The worked example of RFC 2617, section 3.5.
        let c = Challenge {
            realm: "testrealm@host.com".into(),
            nonce: "dcd98b7102dd2f0e8b11d0f600bfb0c093".into(),
            opaque: Some("5ccc069c403ebaf9f0171e9517f40e41".into()),
            qop_auth: true,
        };
        let answer = Answer {
            user: "Mufasa",
            password: "Circle Of Life",
            method: "GET",
            uri: "/dir/index.html",
            nc: 1,
            cnonce: "0a4f113b",
        };
        let r = answer.response(&c);
        assert_eq!(r, "6629fae49393a05397450978507c4ef1");
    }

    #[test]
    fn challenge_round_trip_and_verification() {
        let c = Challenge {
            realm: "validusers@robotwebservices.com".into(),
            nonce: "abc123".into(),
            opaque: Some("xyz".into()),
            qop_auth: true,
        };
        let parsed = Challenge::parse(&c.header()).unwrap();
        assert_eq!(parsed, c);
        let auth = Answer {
            user: "Default User",
            password: "robotics",
            method: "GET",
            uri: "/rw/system?json=1",
            nc: 1,
            cnonce: "cn",
        }
        .header(&c);
        assert!(verify(&auth, &c, "GET", "Default User", "robotics"));
        assert!(!verify(&auth, &c, "GET", "Default User", "wrong"));
        assert!(!verify(&auth, &c, "POST", "Default User", "robotics"));
        assert!(Challenge::parse("Basic realm=\"x\"").is_none());
    }
}

//! The client side of RWS authentication as a pure state machine: which header the next
//! request carries, and what a 401 reply means. RWS 1.0 answers a Digest challenge once and
//! then rides on the session cookie; RWS 2.0 sends Basic credentials until it has a cookie.
//! A session the controller drops (a 401 with a cookie) is re-authenticated once per
//! request; credentials refused twice in a row are an error, never a retry loop.

use crate::digest::{Answer, Challenge};
use crate::version::{Version, basic_auth};

/// A header to send: `Cookie` or `Authorization`, and its value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Header {
    Cookie(String),
    Authorization(String),
}

/// What the next request carries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Prepared {
    pub header: Option<Header>,
    /// Whether it carries credentials (a login), rather than a session cookie or nothing.
    pub credentials: bool,
}

/// What to do after a 401.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unauthorized {
    /// Send the request again (with fresh credentials); `reauthentication` when a session
    /// was dropped.
    Retry { reauthentication: bool },
    /// The credentials are refused.
    Refused,
}

/// The authentication state of one client. Its `Debug` never shows the password or the
/// session cookie.
#[derive(Clone)]
pub struct Auth {
    version: Version,
    user: String,
    password: String,
    cookies: Vec<(String, String)>,
    challenge: Option<Challenge>,
    nc: u32,
}

impl std::fmt::Debug for Auth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Auth")
            .field("version", &self.version)
            .field("user", &self.user)
            .field("session", &self.has_session())
            .field("challenged", &self.challenge.is_some())
            .finish()
    }
}

impl Auth {
    pub fn new(version: Version, user: &str, password: &str) -> Auth {
        Auth {
            version,
            user: user.to_string(),
            password: password.to_string(),
            cookies: Vec::new(),
            challenge: None,
            nc: 0,
        }
    }

    /// Whether a session cookie is held.
    pub fn has_session(&self) -> bool {
        !self.cookies.is_empty()
    }

    /// The header for a `method` request of `uri` (path and query): the session cookie,
    /// else Basic credentials (RWS 2.0), else the answer to the last Digest challenge.
    pub fn prepare(&mut self, method: &str, uri: &str) -> Prepared {
        if !self.cookies.is_empty() {
            let c: Vec<String> = self
                .cookies
                .iter()
                .map(|(n, v)| format!("{n}={v}"))
                .collect();
            return Prepared {
                header: Some(Header::Cookie(c.join("; "))),
                credentials: false,
            };
        }
        if self.version == Version::V2 {
            let auth = basic_auth(&self.user, &self.password);
            return Prepared {
                header: Some(Header::Authorization(auth)),
                credentials: true,
            };
        }
        let Some(ch) = &self.challenge else {
            return Prepared {
                header: None,
                credentials: false,
            };
        };
        self.nc += 1;
        let cnonce = format!(
            "{:016x}",
            u64::from(self.nc).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        );
        let auth = Answer {
            user: &self.user,
            password: &self.password,
            method,
            uri,
            nc: self.nc,
            cnonce: &cnonce,
        }
        .header(ch);
        Prepared {
            header: Some(Header::Authorization(auth)),
            credentials: true,
        }
    }

    /// A 401 to a request that carried `sent` (`prepare`'s answer); `retried` when this
    /// request already answered a fresh challenge; `www_authenticate` is the reply's
    /// header. The session cookie is dropped either way.
    pub fn unauthorized(
        &mut self,
        sent: &Prepared,
        retried: bool,
        www_authenticate: Option<&str>,
    ) -> Unauthorized {
        if retried {
            return Unauthorized::Refused;
        }
        let had_session = !self.cookies.is_empty();
        self.cookies.clear();
        if self.version == Version::V2 {
            // Basic: the credentials go with the next attempt as they are.
            if sent.credentials {
                return Unauthorized::Refused;
            }
        } else {
            let Some(ch) = www_authenticate.and_then(Challenge::parse) else {
                return Unauthorized::Refused;
            };
            self.challenge = Some(ch);
            self.nc = 0;
        }
        Unauthorized::Retry {
            reauthentication: had_session,
        }
    }

    /// Keeps the cookie of a `Set-Cookie` header value (name and value; attributes dropped).
    pub fn remember_cookie(&mut self, set_cookie: &str) {
        let Some((name, value)) = set_cookie.split(';').next().and_then(|p| p.split_once('='))
        else {
            return;
        };
        let (name, value) = (name.trim().to_string(), value.trim().to_string());
        self.cookies.retain(|(n, _)| *n != name);
        self.cookies.push((name, value));
    }

    /// Forgets the session (after a logout).
    pub fn forget_session(&mut self) {
        self.cookies.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CHALLENGE: &str = r#"Digest realm="validusers@robapi.abb", nonce="abc", qop="auth""#;

    #[test]
    fn digest_answers_the_challenge_once_then_rides_on_the_cookie() {
        let mut a = Auth::new(Version::V1, "Default User", "robotics");
        let first = a.prepare("GET", "/rw/panel/ctrlstate");
        assert_eq!(first.header, None, "nothing to answer yet");
        assert_eq!(
            a.unauthorized(&first, false, Some(CHALLENGE)),
            Unauthorized::Retry {
                reauthentication: false
            }
        );
        let second = a.prepare("GET", "/rw/panel/ctrlstate");
        assert!(second.credentials);
        let Some(Header::Authorization(h)) = &second.header else {
            panic!("{second:?}")
        };
        assert!(h.starts_with("Digest ") && h.contains("nc=00000001"), "{h}");
        a.remember_cookie("-http-session-=1::http.session::abc; path=/; httponly");
        let third = a.prepare("GET", "/rw/panel/ctrlstate");
        assert_eq!(
            third.header,
            Some(Header::Cookie("-http-session-=1::http.session::abc".into()))
        );
        assert!(!third.credentials);
    }

    #[test]
    fn a_dropped_session_is_reauthenticated_and_counted() {
        let mut a = Auth::new(Version::V1, "u", "p");
        a.remember_cookie("ABBCX=42");
        let sent = a.prepare("GET", "/x");
        assert_eq!(
            a.unauthorized(&sent, false, Some(CHALLENGE)),
            Unauthorized::Retry {
                reauthentication: true
            }
        );
        assert!(!a.has_session());
        assert!(a.prepare("GET", "/x").credentials);
    }

    #[test]
    fn refused_credentials_are_not_retried() {
        let mut a = Auth::new(Version::V1, "u", "wrong");
        let sent = a.prepare("GET", "/x");
        assert!(matches!(
            a.unauthorized(&sent, false, Some(CHALLENGE)),
            Unauthorized::Retry { .. }
        ));
        let sent = a.prepare("GET", "/x");
        assert_eq!(
            a.unauthorized(&sent, true, Some(CHALLENGE)),
            Unauthorized::Refused
        );
        // A 401 without a digest challenge cannot be answered.
        let mut b = Auth::new(Version::V1, "u", "p");
        let sent = b.prepare("GET", "/x");
        assert_eq!(b.unauthorized(&sent, false, None), Unauthorized::Refused);
    }

    #[test]
    fn basic_sends_credentials_until_a_cookie_and_a_401_to_them_is_final() {
        let mut a = Auth::new(Version::V2, "Default User", "robotics");
        let sent = a.prepare("GET", "/x");
        assert_eq!(
            sent.header,
            Some(Header::Authorization(basic_auth(
                "Default User",
                "robotics"
            )))
        );
        assert_eq!(a.unauthorized(&sent, false, None), Unauthorized::Refused);
        a.remember_cookie("session=9");
        let sent = a.prepare("GET", "/x");
        assert!(!sent.credentials);
        assert_eq!(
            a.unauthorized(&sent, false, None),
            Unauthorized::Retry {
                reauthentication: true
            }
        );
    }

    #[test]
    fn debug_output_shows_neither_password_nor_cookie() {
        let mut a = Auth::new(Version::V1, "u", "s3cret");
        a.remember_cookie("session=t0ken");
        let text = format!("{a:?}");
        assert!(
            !text.contains("s3cret") && !text.contains("t0ken"),
            "{text}"
        );
    }

    #[test]
    fn a_cookie_of_the_same_name_replaces_the_old_one() {
        let mut a = Auth::new(Version::V1, "u", "p");
        a.remember_cookie("a=1");
        a.remember_cookie("b=2; path=/");
        a.remember_cookie("a=3");
        assert_eq!(
            a.prepare("GET", "/").header,
            Some(Header::Cookie("b=2; a=3".into()))
        );
        a.remember_cookie("garbage-without-equals");
        a.forget_session();
        assert!(!a.has_session());
    }
}

//! What differs between RWS 1.0 (IRC5, RobotWare 6) and RWS 2.0 (OmniCore, RobotWare 7):
//! resource paths, media types, the authentication scheme and mastership. Pure.

/// The protocol version of a controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Version {
    /// HTTP, digest authentication, `?json=1`.
    #[default]
    V1,
    /// HTTPS, basic authentication, `application/hal+json;v=2.0`, edit mastership for writes.
    V2,
}

impl Version {
    /// From the configuration's `rws_version` (1 or 2).
    pub fn from_number(n: u8) -> Option<Version> {
        match n {
            1 => Some(Version::V1),
            2 => Some(Version::V2),
            _ => None,
        }
    }

    pub fn joint_target(self) -> &'static str {
        match self {
            Version::V1 => "/rw/motionsystem/mechunits/ROB_1/jointtarget?json=1",
            Version::V2 => "/rw/motionsystem/mechunits/ROB_1/jointtarget",
        }
    }

    pub fn execution(self) -> &'static str {
        match self {
            Version::V1 => "/rw/rapid/execution?json=1",
            Version::V2 => "/rw/rapid/execution",
        }
    }

    pub fn ctrl_state(self) -> &'static str {
        match self {
            Version::V1 => "/rw/panel/ctrlstate?json=1",
            Version::V2 => "/rw/panel/ctrl-state",
        }
    }

    /// Where a RAPID variable of T_ROB1 is read.
    pub fn symbol_read(self, module: &str, name: &str) -> String {
        match self {
            Version::V1 => format!("/rw/rapid/symbol/data/RAPID/T_ROB1/{module}/{name}?json=1"),
            Version::V2 => format!("/rw/rapid/symbol/RAPID/T_ROB1/{module}/{name}/data"),
        }
    }

    /// Where a RAPID variable of T_ROB1 is written (POST, form `value=<literal>`).
    pub fn symbol_write(self, module: &str, name: &str) -> String {
        match self {
            Version::V1 => format!("/rw/rapid/symbol/data/RAPID/T_ROB1/{module}/{name}?action=set"),
            Version::V2 => format!("/rw/rapid/symbol/RAPID/T_ROB1/{module}/{name}/data"),
        }
    }

    /// Edit mastership request and release (RWS 2.0 only; RWS 1.0 writes RAPID data in
    /// AUTO without it).
    pub fn mastership(self) -> Option<(&'static str, &'static str)> {
        match self {
            Version::V1 => None,
            Version::V2 => Some(("/rw/mastership/edit/request", "/rw/mastership/edit/release")),
        }
    }

    /// The `Accept` header of every request, if the version needs one.
    pub fn accept(self) -> Option<&'static str> {
        match self {
            Version::V1 => None,
            Version::V2 => Some("application/hal+json;v=2.0"),
        }
    }

    /// The `Content-Type` of form posts (RWS 2.0 answers 406 to any other).
    pub fn form_type(self) -> &'static str {
        match self {
            Version::V1 => "application/x-www-form-urlencoded",
            Version::V2 => "application/x-www-form-urlencoded;v=2.0",
        }
    }
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// The `Authorization` header of HTTP basic authentication.
pub fn basic_auth(user: &str, password: &str) -> String {
    format!("Basic {}", base64(format!("{user}:{password}").as_bytes()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
        assert_eq!(
            basic_auth("Default User", "robotics"),
            "Basic RGVmYXVsdCBVc2VyOnJvYm90aWNz"
        );
    }

    #[test]
    fn paths_differ_by_version() {
        assert_eq!(Version::from_number(2), Some(Version::V2));
        assert_eq!(Version::from_number(3), None);
        assert!(
            Version::V2
                .symbol_read("CalibStep", "done")
                .ends_with("/CalibStep/done/data")
        );
        assert!(
            Version::V1
                .symbol_write("CalibStep", "done")
                .ends_with("?action=set")
        );
        assert!(Version::V1.mastership().is_none() && Version::V2.mastership().is_some());
    }
}

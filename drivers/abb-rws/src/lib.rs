//! ABB Robot Web Services: RWS 1.0 (IRC5 / RobotWare 6: HTTP, Digest, XHTML or JSON) and
//! RWS 2.0 (OmniCore / RobotWare 7: HTTPS, Basic, HAL+JSON).
//!
//! # Layout
//! - [`version`]: what differs between RWS 1.0 and 2.0 (paths, media types, Basic).
//! - [`digest`]: HTTP Digest authentication, both sides (pure).
//! - [`auth`]: the client's authentication state machine (pure): cookie, Basic or Digest.
//! - [`resource`]: resource paths and JSON body parsing (pure).
//! - [`client`]: a rate-limited client reusing one session: digest once, then cookies;
//!   re-authentication on 401, back-off on 503, logout on shutdown.
//! - [`sim`]: a simulated controller-side RWS server (1.0 with Digest, 2.0 over HTTPS
//!   with Basic).

pub mod auth;
pub mod client;
pub mod digest;
pub mod resource;
#[cfg(feature = "sim")]
pub mod sim;
pub mod version;

//! ABB Robot Web Services (RWS 1.0, IRC5 / RobotWare 6).
//!
//! # Layout
//! - [`digest`]: HTTP Digest authentication, both sides (pure).
//! - [`resource`]: resource paths and JSON body parsing (pure).
//! - [`client`]: a rate-limited client reusing one session: digest once, then cookies;
//!   re-authentication on 401, back-off on 503, logout on shutdown.
//! - [`sim`]: a simulated controller-side RWS 1.0 server with digest authentication.

pub mod client;
pub mod digest;
pub mod resource;
pub mod sim;
pub mod version;

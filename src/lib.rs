//! The command-line layer that `calibrate` (`crates/calibrate`) and `acquire`
//! (`crates/acquire`) share: how much they say and when they colour it ([`cli`]), output
//! that survives a broken stream ([`console`] and its macros `note!`, `tell!`, `say!`,
//! `say_raw!`), and the checks and atomic writes of the files they produce ([`files`]).
//!
//! This package also holds the integration tests (`tests/`) and benchmarks (`benches/`)
//! of the workspace; it depends on no calibration, daemon or async crate itself, so each
//! binary's package carries only what that binary needs.

pub mod cli;
#[macro_use]
pub mod console;
pub mod files;

//! The live view of a run (`acquire --live ADDR`): the channels the log gets, streamed to
//! Foxglove over its WebSocket protocol while the run goes on. `protocol` is the pure
//! codec, `server` the thin async server around it.

pub mod protocol;
pub mod server;

pub use server::{LiveFeed, LiveView};

//! The acquisition log: one MCAP file format shared by the daemon that writes it and the
//! calibration that reads it.
//!
//! - [`records`]: the topics, the JSON message of each and its JSON Schema.
//! - [`recorder`]: an MCAP file being written (chunking, splits, the `.active` name).
//! - [`writer`]: the recorder on its own thread, fed in batches, so the run loop never
//!   waits for the disk.
//! - [`reader`]: reading a log back, whole or cut off, and re-deriving its points.
//! - [`validate`]: the bounds check that makes a damaged file read like a cut-off one.
//! - [`measure`]: the measurement window, the definition of a point: the I/O-free state
//!   machine the daemon runs live and the reader re-runs over the raw streams.

pub mod measure;
pub mod reader;
pub mod recorder;
pub mod records;
pub mod validate;
pub mod writer;

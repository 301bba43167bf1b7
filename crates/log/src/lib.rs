//! The acquisition log: one MCAP file format shared by the daemon that writes it and the
//! calibration that reads it.
//!
//! - [`records`]: the topics, the JSON message of each and its JSON Schema.
//! - [`foxglove`]: Foxglove's own message types and published schemas, for the channels
//!   Foxglove shows as a moving robot.
//! - [`recorder`]: an MCAP file being written (chunking, splits, the `.active` name).
//! - [`writer`]: the recorder on its own thread, fed in batches, so the run loop never
//!   waits for the disk.
//! - [`reader`]: reading a log back, whole or cut off, and re-deriving its points.
//! - [`ros2`]: the joint stream and the cable length as a ROS 2 bag (CDR, `ros2msg`), and
//!   such a bag read back; [`ros2_static`]: what such a bag carries beside the streams
//!   (the URDF, the guessed frames, the run).
//! - `cdr`: the CDR writer the ROS 2 messages are made with.
//! - [`validate`]: the bounds check that makes a damaged file read like a cut-off one.
//! - [`measure`]: the measurement window, the definition of a point: the I/O-free state
//!   machine the daemon runs live and the reader re-runs over the raw streams.

mod cdr;
pub mod foxglove;
pub mod measure;
pub mod reader;
pub mod recorder;
pub mod records;
pub mod ros2;
pub mod ros2_static;
pub mod scene_file;
pub mod validate;
pub mod writer;

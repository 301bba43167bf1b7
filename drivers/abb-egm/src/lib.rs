//! ABB Externally Guided Motion (EGM) position stream.
//!
//! # Layout
//! - [`messages`]: the EGM protobuf messages, written by hand (field 9 left undeclared).
//! - [`codec`]: pure decode of `EgmRobot` and encode of `EgmRobot`/`EgmSensor`.
//! - [`seq`]: sequence-number tracking (gaps, repeats, session restarts).
//! - [`gate`]: source-port pinning and confirmation of forward jumps (pure).
//! - [`udp`]: the receiver socket loop, accepting the configured controller only.
//! - [`sim`]: a simulated controller-side sender with jitter and loss.

pub mod codec;
pub mod gate;
pub mod messages;
pub mod seq;
#[cfg(feature = "sim")]
pub mod sim;
pub mod udp;

pub use codec::{DecodeError, ROBOT_AXES, RobotSample, decode_robot, encode_robot, encode_sensor};
pub use seq::{SeqEvent, SeqStats, SeqTracker};
pub use udp::{EgmReceiver, Received, RecvStats};

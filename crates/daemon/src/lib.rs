//! The acquisition daemon of cablecal and the simulated cell it is tested against.
//!
//! - [`acquire`]: the configuration file, the pose plan, the device streams (EGM, RWS,
//!   indicator), the run loop that measures points into the log, commissioning commands.
//! - [`error`]: the error of every `acquire` command and its exit code.
//! - [`cell`]: joint-space motion profiles as a controller executes them (pure).
//! - [`live`]: the live view (`--live`): the log's channels over Foxglove's WebSocket
//!   protocol while a run goes on.
//! - [`sim`]: the simulated cell: a controller that speaks EGM and RWS on loopback and
//!   follows true kinematics its nominal model does not know, and a simulated indicator.
//!
//! The log format is `cablecal-log`; the robot model is `cablecal-model`.

pub mod acquire;
pub mod cell;
pub mod error;
pub mod live;
pub mod sim;

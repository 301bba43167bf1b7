//! Drawstring (cable) displacement indicator over Modbus RTU on RS-485.
//!
//! # Layout
//! - [`config`]: the `[indicator]` configuration table and its validation (key names are a
//!   contract).
//! - [`rtu`]: Modbus RTU framing and CRC, both sides, pure.
//! - [`decode`]: the register map: registers to engineering value and back.
//! - [`timing`]: wire time, t3.5 and the theoretical poll limit.
//! - [`reading`]: readings with monotonic and wall-clock stamps, faults and their counts.
//! - [`client`]: the async client over tokio-serial, with timeouts and resynchronisation.
//! - [`sim`]: a simulated indicator on an in-process pty, with wire timing and fault
//!   injection.

pub mod client;
pub mod config;
pub mod decode;
pub mod reading;
pub mod rtu;
#[cfg(feature = "sim")]
pub mod sim;
pub mod timing;

pub use client::{Indicator, OpenError, Opener, SerialOpener, TareError};
pub use config::{ConfigError, IndicatorConfig, IndicatorFile};
pub use reading::{Fault, FaultCounts, Reading, Stamp};

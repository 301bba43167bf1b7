//! The acquisition side: the daemon's configuration file and the commissioning commands.

pub mod clock;
pub mod commission;
pub mod config;
pub mod log_writer;
pub mod observe;
pub mod plan;
pub mod recorder;
pub mod records;
pub mod run;
pub mod settings;
pub mod start;
pub mod streams;
pub mod window;

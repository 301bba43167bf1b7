//! The acquisition side: the daemon's configuration file and the commissioning commands.

pub mod clock;
pub mod commission;
pub mod config;
pub mod observe;
pub mod plan;
pub mod run;
pub mod settings;
pub mod start;
pub mod streams;

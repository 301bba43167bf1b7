//! The acquisition side: the daemon's configuration file and the commissioning commands.

pub mod commission;
pub mod config;
pub mod sim_robot;

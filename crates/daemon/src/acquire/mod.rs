//! The acquisition daemon: the configuration file ([`config`], [`settings`]), the pose
//! plan ([`plan`]), the device streams ([`streams`]: EGM, the pose stepper over RWS, the
//! indicator), the clock estimate ([`clock`]), the robot time a run costs ([`cell_time`]), the run loop that measures points into the
//! log ([`run`], [`observe`] for progress and systemd), the start of a run from the command
//! line ([`start`]) and the commissioning commands ([`commission`]).

pub mod cell_time;
pub mod clock;
pub mod commission;
pub mod config;
pub mod dir_lock;
pub mod observe;
pub mod online;
pub mod plan;
pub mod plan_export;
pub mod run;
pub mod settings;
pub mod start;
pub mod streams;
pub mod tare;
pub mod tour;

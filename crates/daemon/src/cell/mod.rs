//! The robot cell's motion logic: joint-space motion profiles as a controller executes
//! them (used by the simulated controller). Pure; no I/O.

pub mod motion;

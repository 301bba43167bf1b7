//! The robot cell's motion logic, shared by the simulated controller and the acquisition
//! daemon: joint-space motion profiles and standstill detection. Pure; no I/O.

pub mod motion;
pub mod settle;

//! Kinematic calibration of an industrial robot from a drawstring (cable) length sensor.
//!
//! # Layout
//! - [`input`]: measurement points and the one seam every input format goes through.
//! - [`calib`]: the model, its analytic Jacobian, identifiability, the methods (EKF, BAS,
//!   QIBAS, EKF-QIBAS, Levenberg–Marquardt) and the train/test pipeline.
//! - [`report`]: terminal tables, JSON and SVG plots of a calibration.
//! - [`cell`]: joint-space motion profiles and standstill detection (pure).
//! - [`acquire`]: the acquisition daemon: configuration, pose plan, the measurement of
//!   points, the MCAP log and the run loop.
//! - [`sim`]: the simulated cell (controller with true kinematics, indicator) on loopback.

pub mod acquire;
pub mod calib;
pub mod cell;
pub mod input;
pub mod report;
pub mod sim;

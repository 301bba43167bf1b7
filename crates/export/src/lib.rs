//! What a calibration hands to the tools around the cell, and the robot programs it reads:
//!
//! - [`joints_csv`]: joint angles from CSV (pose plans, compensation targets);
//! - [`rapid`]: `jointtarget` declarations of ABB RAPID modules, read and written, and a
//!   module that visits a list of targets with `MoveAbsJ`; [`rapid_name`]: the identifiers
//!   and comments such a module may hold, made from any input;
//! - [`urdf`]: the robot file as a URDF (one revolute joint per DH row, metres and radians);
//!   [`urdf_template`]: a calibration written into the user's own URDF.
//!
//! - [`frames`]: that chain as named transforms at given joints (for `/tf` and scenes).
//!
//! Everything here is text in, text out: no files, no clocks.

pub mod frames;
pub mod joints_csv;
pub mod rapid;
pub mod rapid_name;
pub mod urdf;
pub mod urdf_template;

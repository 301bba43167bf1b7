//! The calibration core of cablecal: everything `calibrate` does, with no async runtime,
//! network or TLS dependency.
//!
//! - [`input`]: reading measurement points from RobotCali CSV files and from the daemon's
//!   MCAP logs (through `cablecal-log`).
//! - [`calib`]: the cable-length model, its analytic Jacobian and identifiability, the twelve
//!   identification methods (EKF, UKF, PF, BAS, QIBAS, EKF-QIBAS, LM, GA, DE, PSO, SA, RBF),
//!   grouped validation, model selection, uncertainty and the pipeline that runs them.
//! - [`report`]: terminal tables, the typed JSON document of the command-line contract, the
//!   calibrated robot file, SVG plots and the per-point CSV.
//! - [`design`]: which poses to measure: an I-optimal order of candidate poses for the
//!   predicted position error over the workspace, every prefix a good design.
//! - [`compensate`]: corrected joint targets for a calibrated robot, read from and written
//!   to CSV and RAPID.
//! - [`schema`]: the JSON Schemas of the `--json` documents, derived from their types.
//!
//! The data model (points, robot file, kinematics) is `cablecal-model`.

pub mod calib;
pub mod compensate;
pub mod design;
pub mod input;
pub mod report;
pub mod schema;

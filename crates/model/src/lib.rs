//! The data model every other part of cablecal builds on, and that depends on nothing of the
//! project: what a measurement point is, the robot file, the forward kinematics of a robot
//! described by it, the non-geometric joint errors, pose groups (k-means of wrist
//! orientations, shared by the daemon's plan, synthetic data and the RBF method) and the
//! seeded RNG that keeps every randomised step reproducible.
//!
//! Units: the robot file is in degrees and millimetres, as a manufacturer's data sheet is;
//! the kinematics take radians and millimetres.

pub mod cluster;
pub mod joint_error;
pub mod kinematics;
pub mod point;
pub mod rng;
pub mod robot;

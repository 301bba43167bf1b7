//! Offline calibration: the cable-length kinematic model, its Jacobian and
//! identifiability, the identification methods and the run that compares them.

pub mod anchor;
pub mod identify;
pub mod kinematics;
pub mod method;
pub mod metrics;
pub mod params;
pub mod pipeline;
pub mod prior;
pub mod residual;
pub mod rng;
pub mod robot;
pub mod run;
pub mod selection;
pub mod solve;
pub mod split;
pub mod synth;

//! Offline calibration: the cable-length kinematic model, its Jacobian and
//! identifiability, the identification methods and the run that compares them.

pub mod anchor;
pub mod cluster;
pub mod fitting;
pub mod identify;
pub mod method;
pub mod metrics;
pub mod model_selection;
pub mod params;
pub mod pipeline;
pub mod plausible;
pub mod prior;
pub mod residual;
pub mod run;
pub mod selection;
pub mod solve;
pub mod split;
pub mod synth;
pub mod uncertainty;
pub mod validation;

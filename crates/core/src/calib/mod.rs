//! Offline calibration: the cable-length kinematic model, its Jacobian and
//! identifiability, the identification methods and the run that compares them.

pub mod anchor;
pub mod fitting;
pub mod identify;
pub mod inner_split;
pub mod measurement;
pub mod method;
pub mod metrics;
pub mod model_selection;
pub mod normal;
pub mod params;
pub mod pipeline;
pub mod plausible;
pub mod prior;
pub mod regions;
pub mod residual;
pub mod rotation;
pub mod run;
pub mod selection;
pub mod selection_rule;
pub mod solve;
pub mod spec;
pub mod split;
pub mod synth;
pub mod tracker_start;
pub mod truth;
pub mod uncertainty;
pub mod validation;
pub mod xyz_check;

/// A name given on the command line (a method, a split) that is not one of those known;
/// the message says which are.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ParseError(pub String);

impl From<String> for ParseError {
    fn from(message: String) -> Self {
        ParseError(message)
    }
}

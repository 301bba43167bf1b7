//! The simulated robot cell: a controller that speaks EGM and RWS on loopback and follows
//! true kinematics its own model does not know, and the whole cell of `acquire --sim`
//! (that controller plus a simulated indicator fed with the true cable length).

pub mod cell;
pub mod options;
pub mod robot;
pub mod truth;

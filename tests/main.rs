//! One integration-test binary (fewer link steps on a small CI machine).

mod common;
mod compensation;
mod coverage;

mod acquire_cli;
mod acquire_run;
mod calibrate_cli;
mod generalisation;
mod hardening;
mod independent;
mod layers;
mod paper_data;
mod pose_stepping;
mod recovery;
mod rws2;
mod tracker;

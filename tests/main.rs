//! One integration-test binary (fewer link steps on a small CI machine).

mod common;
mod compensation;
mod coverage;
mod docs;

mod acquire_cli;
mod acquire_run;
mod calibrate_cli;
mod cli_conventions;
mod generalisation;
mod golden;
mod hardening;
mod independent;
mod layers;
mod output_kinds;
mod outputs;
mod package;
mod paper_data;
mod plots;
mod pose_stepping;
mod recovery;
mod report_scene;
mod rws2;
mod schema;
mod tracker;

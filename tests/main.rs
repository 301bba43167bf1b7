//! One integration-test binary (fewer link steps on a small CI machine).

mod common;

mod calibrate_cli;
mod paper_data;
mod recovery;

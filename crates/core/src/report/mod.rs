//! Presenting a calibration: a summary over folds, the paper-style terminal tables, the
//! JSON object of the command-line contract, the calibrated robot file, SVG plots and the
//! per-point CSV.

mod closing;
mod deviation;
pub mod document;
mod heat;
mod held_out;
mod json;
mod plots;
mod points;
mod scene;
mod summary;
mod table;
mod warnings;

pub use closing::{closing_line, fold_lines};
pub use document::{FORMAT_VERSION, Report, report_schema};
pub use json::{report, truth_of, with_truth};
pub use plots::render_report;
pub use points::points_csv;
pub use scene::render_scene;
pub use summary::{MethodSummary, Summary, summarise};
pub use table::{
    dh_table, headline_text, identifiability_text, metrics_table, orientation_table, pooled_text,
    position_text, selection_text, timing_table, truth_text, uncertainty_table, validation_text,
};
pub use warnings::warnings;

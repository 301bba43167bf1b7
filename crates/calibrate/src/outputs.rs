//! How `calibrate` writes its files: never onto one of its inputs (checked before the work
//! starts, by file identity, so another name or a link to the input is caught too), never
//! over an existing file without `--force`, and whole or not at all ([`crate::files`]).

use crate::error::{Error, Result, bad};
use std::path::Path;

/// Checks every output before the work starts ([`crate::files::check_outputs`]: none is
/// an input, each can be written, an existing one only with `force`), and the `--report`
/// directory, if given. Refused: exit 2.
pub(crate) fn check_outputs(
    outputs: &[(&str, &Path)],
    inputs: &[&Path],
    report: Option<&Path>,
    force: bool,
) -> Result<()> {
    crate::files::check_outputs(outputs, inputs, force).map_err(bad)?;
    if let Some(dir) = report {
        crate::files::check_output_dir("--report", dir, force).map_err(bad)?;
    }
    Ok(())
}

/// Writes `text` to `path` whole or not at all (see [`crate::files`]).
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::files::write_atomically(path, bytes).map_err(|e| Error::write(path, "write", e))
}

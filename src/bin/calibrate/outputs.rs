//! How `calibrate` writes its files: never onto one of its inputs (checked before the work
//! starts, by file identity, so another name or a link to the input is caught too), never
//! over an existing file without `--force`, and whole or not at all ([`crate::files`]).

use super::bad;
use anyhow::{Context, Result};
use std::path::Path;

/// Refuses (exit 2) an output that is one of `inputs`: `outputs` and `inputs` are
/// (flag, path) pairs; `-` (standard output) is never a file.
pub(crate) fn refuse_inputs_as_outputs(outputs: &[(&str, &Path)], inputs: &[&Path]) -> Result<()> {
    for (flag, out) in outputs {
        crate::files::check_not_input(flag, out, inputs).map_err(bad)?;
    }
    Ok(())
}

/// Checks every output before the work starts: none is one of `inputs`
/// ([`refuse_inputs_as_outputs`]), and each can be written ([`crate::files::check_output`];
/// an existing one only with `force`). `report` is the `--report` directory, if given.
pub(crate) fn check_outputs(
    outputs: &[(&str, &Path)],
    inputs: &[&Path],
    report: Option<&Path>,
    force: bool,
) -> Result<()> {
    refuse_inputs_as_outputs(outputs, inputs)?;
    for (flag, out) in outputs {
        crate::files::check_output(flag, out, force).map_err(bad)?;
    }
    if let Some(dir) = report {
        crate::files::check_output_dir("--report", dir, force).map_err(bad)?;
    }
    Ok(())
}

/// Writes `text` to `path` whole or not at all (see [`crate::files`]).
pub(crate) fn write_atomically(path: &Path, text: &str) -> Result<()> {
    crate::files::write_atomically(path, text.as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))
}

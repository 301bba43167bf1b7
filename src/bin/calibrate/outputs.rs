//! How `calibrate` writes its files: never onto one of its inputs (checked before the work
//! starts, by file identity, so another name or a link to the input is caught too), and
//! whole or not at all ([`crate::files`]).

use super::bad;
use anyhow::{Context, Result};
use std::os::unix::fs::MetadataExt as _;
use std::path::Path;

/// Device and inode of an existing file.
fn identity(path: &Path) -> Option<(u64, u64)> {
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// Refuses (exit 2) an output that is one of `inputs`: `outputs` and `inputs` are
/// (flag, path) pairs; `-` (standard output) is never a file.
pub(crate) fn refuse_inputs_as_outputs(outputs: &[(&str, &Path)], inputs: &[&Path]) -> Result<()> {
    let inputs: Vec<(&Path, (u64, u64))> = inputs
        .iter()
        .filter_map(|p| identity(p).map(|id| (*p, id)))
        .collect();
    for (flag, out) in outputs {
        if *out == Path::new("-") {
            continue;
        }
        let Some(id) = identity(out) else { continue };
        if let Some((input, _)) = inputs.iter().find(|(_, i)| *i == id) {
            return Err(bad(format!(
                "{flag} {}: that is the input {}, which it would overwrite; give another file",
                out.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// Writes `text` to `path` whole or not at all (see [`crate::files`]).
pub(crate) fn write_atomically(path: &Path, text: &str) -> Result<()> {
    crate::files::write_atomically(path, text.as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))
}

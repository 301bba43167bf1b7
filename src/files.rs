//! How both binaries write the files they are asked for: through a temporary file in the
//! target's directory (created exclusively, under a random name), synced and then moved
//! into place whole. A failed write (a full disk) leaves the old file or none, never half
//! of one, and a symbolic link at the target is replaced, not written through. Included by
//! each binary.

use std::io::Write as _;
use std::path::Path;

/// The name every temporary output starts with (never left behind; the tests look for it).
const TEMP_PREFIX: &str = ".cablecal-";

/// A synced temporary file holding `bytes`, in the directory `path` will be in.
fn staged(path: &Path, bytes: &[u8]) -> std::io::Result<tempfile::NamedTempFile> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(TEMP_PREFIX)
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    Ok(tmp)
}

/// Writes `bytes` to `path`, replacing what is there.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    staged(path, bytes)?
        .persist(path)
        .map(drop)
        .map_err(|e| e.error)
}

/// Writes `bytes` to `path`, which must not exist (`AlreadyExists` otherwise, also when it
/// appears meanwhile).
#[allow(
    dead_code,
    reason = "acquire's export-ros2 uses it; calibrate, which includes this file too, does not"
)]
pub(crate) fn write_new(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if path.symlink_metadata().is_ok() {
        return Err(std::io::ErrorKind::AlreadyExists.into());
    }
    staged(path, bytes)?
        .persist_noclobber(path)
        .map(drop)
        .map_err(|e| e.error)
}

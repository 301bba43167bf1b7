//! How both binaries write the files they are asked for. Before any work, every output
//! path is checked ([`check_output`]): one that exists is refused unless `--force`, and its
//! directory must exist and be writable. The write itself goes through a temporary file in
//! the target's directory (created exclusively, under a random name), synced and then moved
//! into place whole. A failed write (a full disk) leaves the old file or none, never half
//! of one, and a symbolic link at the target is replaced, not written through.

use std::io::Write as _;
use std::os::unix::fs::PermissionsExt as _;
use std::path::Path;

/// The name every temporary output starts with (never left behind; the tests look for it).
const TEMP_PREFIX: &str = ".cablecal-";

/// The directory `path` is or will be in (`.` for a bare file name).
fn directory_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// A synced temporary file holding `bytes`, in the directory `path` will be in.
fn staged(path: &Path, bytes: &[u8]) -> std::io::Result<tempfile::NamedTempFile> {
    let dir = directory_of(path);
    // The mode a plain write would give: the old file's, else 0666 less the umask
    // (tempfile's own default, 0600, would hide a robot file from the service user).
    let mode = std::fs::metadata(path)
        .ok()
        .filter(std::fs::Metadata::is_file)
        .map_or(0o666, |m| m.permissions().mode() & 0o7777);
    let mut tmp = tempfile::Builder::new()
        .prefix(TEMP_PREFIX)
        .permissions(std::fs::Permissions::from_mode(mode))
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    Ok(tmp)
}

/// Device and inode of an existing file.
fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt as _;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

/// Checks every output before the work starts: none is one of `inputs` ([`check_not_input`];
/// every output is checked for that first, as it is the graver mistake), and each can be
/// written ([`check_output`]; an existing one only with `force`). `outputs` are (flag,
/// path) pairs; `Err` is the message for the user (bad usage, exit 2).
pub fn check_outputs(
    outputs: &[(&str, &Path)],
    inputs: &[&Path],
    force: bool,
) -> Result<(), String> {
    for (flag, out) in outputs {
        check_not_input(flag, out, inputs)?;
    }
    for (flag, out) in outputs {
        check_output(flag, out, force)?;
    }
    Ok(())
}

/// Refuses `out`, given to `flag`, if it is one of `inputs`, by file identity: another
/// name or a link to an input is caught too. `-` (standard output) is never a file.
fn check_not_input(flag: &str, out: &Path, inputs: &[&Path]) -> Result<(), String> {
    if out == Path::new("-") {
        return Ok(());
    }
    let Some(id) = identity(out) else {
        return Ok(());
    };
    match inputs.iter().find(|i| identity(i) == Some(id)) {
        Some(input) => Err(format!(
            "{flag} {}: that is the input {}, which it would overwrite; give another file",
            out.display(),
            input.display()
        )),
        None => Ok(()),
    }
}

/// Whether `path`, given to `flag`, can be written: `-` (standard output) always; a file
/// only if it does not exist (or `force`), is not a directory, and its directory exists and
/// is writable. `Err` is the message for the user (bad usage, exit 2), naming the flag and
/// the path.
fn check_output(flag: &str, path: &Path, force: bool) -> Result<(), String> {
    if path == Path::new("-") {
        return Ok(());
    }
    let at = format!("{flag} {}", path.display());
    if let Ok(meta) = path.symlink_metadata() {
        if meta.is_dir() {
            return Err(format!("{at}: is a directory; give a file name"));
        }
        if !force {
            return Err(format!(
                "{at}: exists; give --force to replace it, or another name"
            ));
        }
    }
    check_directory_of(&at, path)
}

/// Whether the directory `dir`, given to `flag` for files of a run's own (`--report`), can
/// take them: it exists and is writable, or can be created in a writable directory; one
/// that holds files already is refused unless `force`.
pub fn check_output_dir(flag: &str, dir: &Path, force: bool) -> Result<(), String> {
    let at = format!("{flag} {}", dir.display());
    match std::fs::read_dir(dir) {
        Ok(mut entries) => {
            if !force && entries.next().is_some() {
                return Err(format!(
                    "{at}: holds files already; give --force to replace them, or another directory"
                ));
            }
            writable(&at, dir)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => check_directory_of(&at, dir),
        Err(e) => Err(format!("{at}: {e}")),
    }
}

/// The directory `path` will be in exists and is writable.
fn check_directory_of(at: &str, path: &Path) -> Result<(), String> {
    let dir = directory_of(path);
    if !dir.is_dir() {
        return Err(format!("{at}: no such directory {}", dir.display()));
    }
    writable(at, dir)
}

fn writable(at: &str, dir: &Path) -> Result<(), String> {
    rustix::fs::access(dir, rustix::fs::Access::WRITE_OK)
        .map_err(|e| format!("{at}: cannot write in {}: {e}", dir.display()))
}

/// Writes `bytes` to `path`, replacing what is there.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    staged(path, bytes)?
        .persist(path)
        .map(drop)
        .map_err(|e| e.error)
}

/// Writes `bytes` to `path`, which must not exist (`AlreadyExists` otherwise, also when it
/// appears meanwhile).
pub fn write_new(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if path.symlink_metadata().is_ok() {
        return Err(std::io::ErrorKind::AlreadyExists.into());
    }
    staged(path, bytes)?
        .persist_noclobber(path)
        .map(drop)
        .map_err(|e| e.error)
}

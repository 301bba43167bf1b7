//! One `acquire` per log directory (review item 14): a run holds an exclusive lock on
//! `.acquire.lock` there from before it looks for an unfinished log to resume until it
//! ends, so a second run cannot resume (and measure again) a log the first is still
//! writing. The kernel drops the lock with the process, so a crash never leaves it held.

use crate::error::AcquireError;
use std::io::{Read as _, Seek as _, Write as _};
use std::path::Path;

/// The name of the lock file in a log directory.
pub const LOCK_FILE: &str = ".acquire.lock";

/// Held for as long as the run owns the directory.
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
}

/// Takes the directory's lock (creating the directory if need be), or says which process
/// holds it.
pub fn lock_log_dir(dir: &Path) -> Result<DirLock, AcquireError> {
    let path = dir.join(LOCK_FILE);
    let cannot =
        |e: std::io::Error| AcquireError::bad(format!("{}: cannot lock: {e}", path.display()));
    std::fs::create_dir_all(dir).map_err(cannot)?;
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(cannot)?;
    match rustix::fs::flock(&file, rustix::fs::FlockOperation::NonBlockingLockExclusive) {
        Ok(()) => {
            // The holder's pid, for the message another run gives.
            let _ = file.set_len(0);
            let _ = write!(file, "{}", std::process::id());
            Ok(DirLock { _file: file })
        }
        Err(rustix::io::Errno::WOULDBLOCK) => {
            let mut holder = String::new();
            let _ = file.rewind().and_then(|_| file.read_to_string(&mut holder));
            Err(AcquireError::bad(format!(
                "{}: another acquire (pid {}) is recording in this log directory; one run per directory",
                dir.display(),
                holder.trim()
            )))
        }
        Err(e) => Err(cannot(e.into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_the_same_directory_is_refused_until_the_first_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let first = lock_log_dir(dir.path()).unwrap();
        let e = lock_log_dir(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("another acquire") && e.contains(&std::process::id().to_string()),
            "{e}"
        );
        drop(first);
        assert!(lock_log_dir(dir.path()).is_ok());
    }
}

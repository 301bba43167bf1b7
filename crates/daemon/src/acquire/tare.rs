//! Tares (zeroing the indicator) as the daemon sees them. A tare changes the cable's zero,
//! so points before and after it need separate offsets: they must not share a session.
//! `acquire indicator --tare` counts each tare in a marker file in the log directory
//! (`tares` there); a run records the count it started with, and `--resume` of a log
//! whose count differs starts a new session.

use std::path::{Path, PathBuf};

/// The log directory as configured: `[acquire] output_dir`, else `$STATE_DIRECTORY` (what
/// the unit gives the service), `state_directory` here. `None`: neither is set; a run then
/// logs to `./recordings`, and a tare is refused ([`directory`]).
pub fn configured_dir(
    output_dir: Option<&str>,
    state_directory: Option<&std::ffi::OsStr>,
) -> Option<PathBuf> {
    output_dir
        .map(PathBuf::from)
        .or_else(|| state_directory.map(PathBuf::from))
}

/// Where `acquire indicator --tare` counts a tare: `--log-dir`, else `[acquire] output_dir`,
/// else `$STATE_DIRECTORY` (`state_directory`): the directory the service's runs resolve
/// too. Unlike a run, a tare never falls back to `./recordings`: from a shell that is almost
/// never the service's directory, and a count there would be silently missed by the resume.
/// `Err` says what to give instead.
pub fn directory(
    flag: Option<&Path>,
    output_dir: Option<&str>,
    state_directory: Option<&std::ffi::OsStr>,
) -> Result<PathBuf, String> {
    let dir = flag
        .map(Path::to_path_buf)
        .or_else(|| configured_dir(output_dir, state_directory))
        .ok_or_else(|| {
            "cannot tell which log directory the tare concerns: give --log-dir DIR (the service's is /var/lib/acquire) or set [acquire] output_dir; nothing was sent".to_string()
        })?;
    if !dir.is_dir() {
        return Err(format!(
            "{}: no such log directory; nothing was sent (a tare is counted beside the logs it concerns)",
            dir.display()
        ));
    }
    Ok(dir)
}

/// The marker file of `dir`.
pub fn marker(dir: &Path) -> PathBuf {
    dir.join("tares")
}

/// Tares recorded in `dir` (0 without a marker; an unreadable one counts as none).
pub fn count(dir: &Path) -> u64 {
    std::fs::read_to_string(marker(dir))
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or(0)
}

/// Counts one more tare in `dir` (written to a temporary file and renamed, so a crash
/// leaves the old count or the new one); returns the new count.
pub fn record(dir: &Path) -> std::io::Result<u64> {
    std::fs::create_dir_all(dir)?;
    let n = count(dir) + 1;
    let tmp = dir.join(format!(".tares-{}", std::process::id()));
    std::fs::write(&tmp, format!("{n}\n"))?;
    std::fs::rename(&tmp, marker(dir))?;
    Ok(n)
}

/// The session a resumed run continues in: the log's own if no tare happened since it
/// started (`logged` is the count it recorded; `None` for logs from before the count),
/// else a new one derived from it.
pub fn session_after(session: &str, logged: Option<u64>, now: u64) -> String {
    match logged {
        Some(n) if n == now => session.to_string(),
        None if now == 0 => session.to_string(),
        _ => format!("{session}-tare{now}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tares_are_counted_and_a_resume_after_one_is_a_new_session() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(count(dir.path()), 0);
        assert_eq!(session_after("s1", Some(0), count(dir.path())), "s1");
        assert_eq!(record(dir.path()).unwrap(), 1);
        assert_eq!(record(dir.path()).unwrap(), 2);
        assert_eq!(count(dir.path()), 2);
        assert_eq!(session_after("s1", Some(0), 2), "s1-tare2");
        assert_eq!(session_after("s1", Some(2), 2), "s1");
        assert_eq!(session_after("s1", None, 0), "s1");
        assert_eq!(session_after("s1", None, 1), "s1-tare1");
    }

    #[test]
    fn a_tare_is_counted_only_where_the_service_would_look() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let ds = d.to_str().unwrap();
        let env = Some(d.as_os_str());
        // The flag wins, then the configuration, then the service's state directory.
        assert_eq!(directory(Some(d), Some("/nonexistent"), None).unwrap(), d);
        assert_eq!(directory(None, Some(ds), Some("/x".as_ref())).unwrap(), d);
        assert_eq!(directory(None, None, env).unwrap(), d);
        // Nothing to go by is refused, not counted in ./recordings; so is a missing one.
        let e = directory(None, None, None).unwrap_err();
        assert!(e.contains("--log-dir") && e.contains("output_dir"), "{e}");
        let e = directory(Some(&d.join("gone")), None, None).unwrap_err();
        assert!(
            e.contains("gone") && e.contains("no such log directory"),
            "{e}"
        );
    }
}

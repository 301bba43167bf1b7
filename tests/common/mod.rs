//! Shared helpers of the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The paths of the two binaries, built once per test run.
struct Binaries {
    acquire: String,
    calibrate: String,
}

/// The path of the workspace binary `name` (`acquire` or `calibrate`). They live in their
/// own packages, so cargo does not hand their paths to these tests. The first call makes
/// sure both are built and current, and the others wait for it: see [`build_binaries`].
pub(crate) fn bin(name: &str) -> &'static str {
    static BUILT: std::sync::OnceLock<Binaries> = std::sync::OnceLock::new();
    let built = BUILT.get_or_init(build_binaries);
    match name {
        "acquire" => &built.acquire,
        "calibrate" => &built.calibrate,
        other => panic!("no workspace binary {other}"),
    }
}

/// Builds the binaries into the directory this test binary runs from
/// (`target/<profile>/deps/..`) by `cargo test --workspace --no-run` with this run's
/// profile: the binary packages' own tests make cargo build them, and the command selects
/// the packages and features `cargo test --workspace` did, so after it (the README's test
/// command) it finds everything fresh in about a second instead of rebuilding the binaries
/// with other features. Run alone (`cargo test --test integration`), it builds what the
/// binaries need of a change, so they are never stale.
fn build_binaries() -> Binaries {
    let exe = std::env::current_exe().expect("the test binary's path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("tests run from target/<profile>/deps");
    let profile = match dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => "test",
        Some(other) => other,
    };
    let target_dir = dir
        .parent()
        .expect("a target directory above the profile's");
    let profile_args = ["--profile", profile, "--target-dir"];
    cargo(
        &[
            &["test", "--workspace", "--no-run", "--quiet"][..],
            &profile_args,
            &[&target_dir.to_string_lossy()],
        ]
        .concat(),
    );
    let path = |name: &str| dir.join(name).to_string_lossy().into_owned();
    Binaries {
        acquire: path("acquire"),
        calibrate: path("calibrate"),
    }
}

/// Runs cargo (the one running these tests) with `args` from the repository root and
/// returns its standard output; a failure fails the test with cargo's message.
pub(crate) fn cargo(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Path of a file under `fixtures/`.
pub(crate) fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(rel)
}

/// A shipped robot file of `config/robots`, as a path argument.
pub(crate) fn robot_file(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/robots")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

/// The arguments that calibrate UR10 Series B, the pose tracker, with the shipped robot
/// file and mapping.
pub(crate) fn ur10_series_b() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = fixture("ipa-ur10-tracker/measurements_joint_configurations.csv");
    let mapping = root.join("config/mappings/ipa-ur10-tracker.toml");
    let text = |p: PathBuf| p.to_string_lossy().into_owned();
    vec![
        text(data),
        "--robot".into(),
        robot_file("ur10.toml"),
        "--mapping".into(),
        text(mapping),
    ]
}

/// The 120-point RobotCali sheet (D1).
pub(crate) fn d1() -> PathBuf {
    fixture("robotcali/RobotCali_Sheet1_120pts.csv")
}

/// The Python interpreter of the independent checks: `$CABLECAL_PYTHON`, else the virtual
/// environment the README's test command makes in `target/pyenv`, else `python3`.
pub(crate) fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("CABLECAL_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/pyenv/bin/python");
    if venv.exists() {
        return venv;
    }
    PathBuf::from("python3")
}

/// Runs the `calibrate` binary with `args`. Every JSON document it prints on success is
/// checked against the shipped JSON Schema of its kind, so that every document the
/// suite produces is validated.
pub(crate) fn calibrate(args: &[&str]) -> Output {
    let out = Command::new(crate::common::bin("calibrate"))
        .args(args)
        .output()
        .expect("calibrate runs");
    if out.status.success() && args.contains(&"--json") {
        let kind = if args.first() == Some(&"compensate") {
            Schema::Compensation
        } else {
            Schema::Report
        };
        assert_valid(kind, &out.stdout, args);
    }
    out
}

/// The JSON documents of `calibrate`, each with its schema shipped in `docs/schema`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Schema {
    Report,
    Compensation,
}

impl Schema {
    /// The shipped schema's path.
    pub(crate) fn path(self) -> PathBuf {
        let name = match self {
            Schema::Report => "calibrate-report.schema.json",
            Schema::Compensation => "compensation.schema.json",
        };
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("docs/schema")
            .join(name)
    }

    fn validator(self) -> &'static jsonschema::Validator {
        static REPORT: std::sync::OnceLock<jsonschema::Validator> = std::sync::OnceLock::new();
        static COMPENSATION: std::sync::OnceLock<jsonschema::Validator> =
            std::sync::OnceLock::new();
        let cell = match self {
            Schema::Report => &REPORT,
            Schema::Compensation => &COMPENSATION,
        };
        cell.get_or_init(|| {
            let text = std::fs::read_to_string(self.path()).expect("the shipped schema");
            let schema: serde_json::Value = serde_json::from_str(&text).expect("schema is JSON");
            jsonschema::draft202012::new(&schema).expect("a valid draft 2020-12 schema")
        })
    }
}

/// Panics with every violation when `stdout` is not one document that `kind` accepts.
pub(crate) fn assert_valid(kind: Schema, stdout: &[u8], args: &[&str]) {
    let doc: serde_json::Value = serde_json::from_slice(stdout)
        .unwrap_or_else(|e| panic!("calibrate {args:?}: standard output is not JSON: {e}"));
    let errors: Vec<String> = kind
        .validator()
        .iter_errors(&doc)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(
        errors.is_empty(),
        "calibrate {args:?}: the document breaks {}:\n{}",
        kind.path().display(),
        errors.join("\n")
    );
}

/// Standard error of a finished command as text.
pub(crate) fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A child process killed when dropped.
pub(crate) struct Killed(pub std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A free UDP port on loopback.
pub(crate) fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts `acquire sim-robot` streaming EGM to `egm_port` with RWS on a free port; returns
/// the process and the RWS base URL it printed.
pub(crate) fn start_sim_robot(egm_port: u16) -> (Killed, String) {
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(crate::common::bin("acquire"))
        .args([
            "sim-robot",
            "--egm-target",
            &format!("127.0.0.1:{egm_port}"),
            "--rws-listen",
            "127.0.0.1:0",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("sim-robot starts");
    let stdout = child.stdout.take().expect("stdout");
    let guard = Killed(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    loop {
        let line = rx
            .recv_timeout(std::time::Duration::from_secs(10))
            .expect("sim-robot prints its addresses");
        if let Some(rest) = line.strip_prefix("RWS 1.0: ") {
            return (
                guard,
                rest.split_whitespace()
                    .next()
                    .unwrap_or_default()
                    .to_string(),
            );
        }
    }
}

/// Starts `acquire sim-indicator` and returns it with the port path it printed.
pub(crate) fn start_sim_indicator() -> (Killed, String) {
    start_sim_indicator_with(None)
}

/// [`start_sim_indicator`] with the `[indicator]` table of `config` (its tare command, say).
pub(crate) fn start_sim_indicator_with(config: Option<&std::path::Path>) -> (Killed, String) {
    let mut command = std::process::Command::new(crate::common::bin("acquire"));
    if let Some(c) = config {
        command.arg("--config").arg(c);
    }
    let mut child = command
        .arg("sim-indicator")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("sim starts");
    use std::io::BufRead;
    let stdout = child.stdout.take().expect("stdout");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = std::io::BufReader::new(stdout).read_line(&mut line);
        let _ = tx.send(line);
    });
    let line = rx
        .recv_timeout(std::time::Duration::from_secs(10))
        .expect("the simulator prints its port");
    (Killed(child), line.trim().to_string())
}

/// A log writer for `path` that starts with `run` (uncompressed, flushed every 100 ms, the
/// simulated cell's configuration attached): for tests that write their own logs.
pub(crate) fn log_writer(
    path: &Path,
    run: &cablecal_log::records::RunMsg,
) -> cablecal_log::writer::LogWriter {
    use cablecal_log::recorder::{FileHead, HeadAttachment, RecorderOptions};
    let opts = RecorderOptions {
        compression: None,
        flush_interval: std::time::Duration::from_millis(100),
        split_bytes: None,
        split_after: None,
    };
    let head = FileHead {
        metadata: Vec::new(),
        attachments: vec![HeadAttachment {
            name: "sim.toml".into(),
            media_type: "application/toml".into(),
            text: String::new(),
        }],
    };
    cablecal_log::writer::LogWriter::start(path, opts, head, run).expect("the log starts")
}

/// Whether this test runs as root with `setpriv`, which checking a service user's file
/// access needs.
pub(crate) fn root_with_setpriv() -> bool {
    let is_root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout == b"0\n");
    is_root && Command::new("setpriv").arg("--version").output().is_ok()
}

/// As the user `uid` in the group `gid` only: the configuration and the password file in
/// `etc` (an `/etc/acquire`) are readable, and neither is writable.
pub(crate) fn assert_service_user_reads_only(etc: &Path, uid: u32, gid: u32) {
    let as_service = |script: String| {
        Command::new("setpriv")
            .args(["--reuid", &uid.to_string(), "--regid", &gid.to_string()])
            .args(["--clear-groups", "sh", "-c", &script])
            .output()
            .unwrap()
    };
    for file in ["acquire.toml", "rws-password"] {
        let path = etc.join(file);
        let read = as_service(format!("cat '{}' >/dev/null", path.display()));
        assert!(read.status.success(), "{file}: {}", stderr(&read));
        let write = as_service(format!("echo x >> '{}'", path.display()));
        assert!(!write.status.success(), "the service user can write {file}");
    }
}

/// The score of `systemd-analyze security`'s "Overall exposure level" line in `text`.
pub(crate) fn exposure_score(text: &str) -> Option<f64> {
    let line = text
        .lines()
        .find(|l| l.contains("Overall exposure level"))?;
    line.split(':')
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// The temporary files `calibrate` and `acquire` stage their outputs in, left in `dir`
/// (there must be none after any run, failed or not).
pub(crate) fn temporaries_in(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".cablecal-"))
        .collect()
}

/// A small tmpfs mounted with `options` (`size=32k`, `ro`), unmounted on drop; `None`
/// where mounting is not allowed (not root): the tests of full and read-only disks skip.
pub(crate) struct Tmpfs(tempfile::TempDir);

impl Tmpfs {
    pub(crate) fn mount(options: &str) -> Option<Tmpfs> {
        let dir = tempfile::tempdir().ok()?;
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir.path())
            .output()
            .is_ok_and(|o| o.status.success());
        ok.then_some(Tmpfs(dir))
    }

    pub(crate) fn path(&self) -> &Path {
        self.0.path()
    }

    /// Fills every page that is left with a file named `filler`.
    pub(crate) fn fill(&self) {
        let mut filler = std::fs::File::create(self.path().join("filler")).unwrap();
        let page = vec![0u8; 4096];
        while std::io::Write::write_all(&mut filler, &page).is_ok() {}
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount")
            .arg(self.0.path())
            .output();
    }
}

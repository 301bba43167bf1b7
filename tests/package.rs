//! The Debian package: `packaging/build-deb` packs the binaries this test run built, and the
//! package unpacked into a scratch root holds what a cell PC needs, with a unit that
//! systemd accepts, rates as locked down, and that nothing enables or starts.

use crate::common::{assert_service_user_reads_only, exposure_score, root_with_setpriv, stderr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// cargo-deb: `$CARGO_DEB`, the one `.ci/run` installs into target/tools, or on PATH.
fn cargo_deb() -> PathBuf {
    if let Some(p) = std::env::var_os("CARGO_DEB") {
        return PathBuf::from(p);
    }
    let local = repo().join("target/tools/bin/cargo-deb");
    if local.exists() {
        return local;
    }
    let on_path = Command::new("cargo-deb").arg("--version").output();
    assert!(
        on_path.is_ok_and(|o| o.status.success()),
        "cargo-deb is missing: run the README's test command (it installs cargo-deb into \
         target/tools) or `cargo install --locked --root target/tools cargo-deb`"
    );
    PathBuf::from("cargo-deb")
}

fn run(cmd: &mut Command) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{cmd:?}: cannot run: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        stderr(&out)
    );
    out
}

/// Builds the package from this test run's binaries (target/debug) and returns its path.
fn build_package() -> PathBuf {
    let bin = PathBuf::from(crate::common::bin("calibrate"));
    assert_eq!(
        bin.parent(),
        Some(repo().join("target/debug").as_path()),
        "packaging/build-deb packs target/debug; this run's binaries are elsewhere"
    );
    run(Command::new(repo().join("packaging/build-deb"))
        .arg("--no-build")
        .env("PROFILE", "dev")
        .env("CARGO_DEB", cargo_deb())
        .current_dir(repo()));
    let version = env!("CARGO_PKG_VERSION");
    let deb = repo().join(format!("target/debian/cablecal_{version}-1_amd64.deb"));
    assert!(deb.exists(), "{} missing", deb.display());
    deb
}

/// No symbol table and no debug information left in an ELF file.
fn assert_stripped(binary: &Path) {
    let out = run(Command::new("readelf").args(["-S", "--wide"]).arg(binary));
    let sections = String::from_utf8_lossy(&out.stdout);
    for name in [".symtab", ".debug_info", ".debug_line"] {
        assert!(
            !sections.contains(name),
            "{} has {name}: not stripped",
            binary.display()
        );
    }
}

const FILES: &[&str] = &[
    "usr/bin/acquire",
    "usr/bin/calibrate",
    "usr/lib/systemd/system/acquire.service",
    "usr/lib/sysusers.d/acquire.conf",
    "etc/acquire/acquire.toml",
    "usr/share/cablecal/robots/irb120.toml",
    "usr/share/cablecal/mappings/ipa-ur10-tracker.toml",
    "usr/share/cablecal/rapid/CalibStep.mod",
    "usr/share/doc/cablecal/README.md",
    "usr/share/doc/cablecal/LICENSE-MIT",
    "usr/share/doc/cablecal/LICENSE-APACHE",
    "usr/share/doc/cablecal/docs/commissioning.md",
    "usr/share/man/man1/acquire.1.gz",
    "usr/share/man/man1/calibrate.1.gz",
    "usr/share/man/man1/calibrate-compensate.1.gz",
    "usr/share/bash-completion/completions/acquire",
    "usr/share/bash-completion/completions/calibrate",
    "usr/share/zsh/vendor-completions/_acquire",
    "usr/share/zsh/vendor-completions/_calibrate",
    "usr/share/fish/vendor_completions.d/acquire.fish",
    "usr/share/fish/vendor_completions.d/calibrate.fish",
];

/// The unit as installed passes `systemd-analyze verify` (its ExecStart pointed at the
/// unpacked binary, which the host lacks) and rates at most 2.0 on `security`.
fn check_unit(root: &Path, scratch: &Path) {
    let unit =
        std::fs::read_to_string(root.join("usr/lib/systemd/system/acquire.service")).unwrap();
    assert!(
        !unit.contains("\n[Install]"),
        "the unit must not be enableable"
    );
    assert!(
        unit.contains("MOVES THE ROBOT"),
        "the unit warns that it moves the robot"
    );
    let exec = root.join("usr/bin/acquire");
    let copy = scratch.join("acquire.service");
    std::fs::write(
        &copy,
        unit.replace(
            "ExecStart=/usr/bin/acquire",
            &format!("ExecStart={}", exec.display()),
        ),
    )
    .unwrap();
    run(Command::new("systemd-analyze").arg("verify").arg(&copy));
    let out = run(Command::new("systemd-analyze")
        .args(["security", "--offline=true", "--no-pager"])
        .arg(format!("--root={}", root.display()))
        .arg("acquire.service"));
    let text = String::from_utf8_lossy(&out.stdout);
    let score = exposure_score(&text).unwrap_or_else(|| panic!("no score: {text}"));
    assert!(score <= 2.0, "{text}");
}

/// Nothing in the maintainer scripts enables or starts the unit, and no `.wants` link is
/// shipped.
fn check_not_enabled(root: &Path, control: &Path) {
    for script in ["postinst", "prerm", "postrm"] {
        let text = std::fs::read_to_string(control.join(script)).unwrap();
        for word in ["enable", "systemctl start", "deb-systemd-invoke start"] {
            let code: Vec<&str> = text
                .lines()
                .filter(|l| !l.trim_start().starts_with('#'))
                .collect();
            assert!(
                !code.iter().any(|l| l.contains(word) && !l.contains("echo")),
                "{script} runs {word}"
            );
        }
    }
    assert!(
        !root.join("etc/systemd").exists(),
        "the package ships systemd links"
    );
}

/// The postinst, run into the scratch root (`DPKG_ROOT`), creates the service user from the
/// sysusers entry and gives its group read access to the configuration and the password
/// file; returns the user's uid and gid.
fn configure(root: &Path, control: &Path) -> (u32, u32) {
    run(Command::new("sh")
        .arg(control.join("postinst"))
        .arg("configure")
        .env("DPKG_ROOT", root));
    let passwd = std::fs::read_to_string(root.join("etc/passwd")).unwrap();
    let entry = passwd
        .lines()
        .find(|l| l.starts_with("acquire:"))
        .unwrap_or_else(|| panic!("no acquire user: {passwd}"));
    let fields: Vec<&str> = entry.split(':').collect();
    assert_eq!(fields[5], "/var/lib/acquire", "{entry}");
    let group = std::fs::read_to_string(root.join("etc/group")).unwrap();
    assert!(
        group
            .lines()
            .any(|l| l.starts_with("dialout:") && l.ends_with(":acquire")),
        "the service user is in dialout: {group}"
    );
    use std::os::unix::fs::MetadataExt as _;
    let gid: u32 = fields[3].parse().unwrap();
    for (path, mode) in [
        ("etc/acquire", 0o750),
        ("etc/acquire/acquire.toml", 0o640),
        ("etc/acquire/rws-password", 0o640),
    ] {
        let meta = std::fs::metadata(root.join(path)).unwrap();
        assert_eq!((meta.mode() & 0o7777, meta.gid()), (mode, gid), "{path}");
    }
    (fields[2].parse().unwrap(), gid)
}

/// As the service user (where this test is root and setpriv exists): it reads the
/// configuration and the password file and can write neither.
fn check_service_user_access(root: &Path, uid: u32, gid: u32) {
    if !root_with_setpriv() {
        eprintln!("needs root and setpriv: the service user's access is not checked");
        return;
    }
    assert_service_user_reads_only(&root.join("etc/acquire"), uid, gid);
}

#[test]
fn the_debian_package_installs_a_service_that_nothing_starts() {
    let deb = build_package();
    let scratch = tempfile::tempdir().unwrap();
    let (root, control) = (scratch.path().join("root"), scratch.path().join("DEBIAN"));
    run(Command::new("dpkg-deb").arg("-x").arg(&deb).arg(&root));
    run(Command::new("dpkg-deb").arg("-e").arg(&deb).arg(&control));
    for f in FILES {
        assert!(root.join(f).is_file(), "{f} missing from the package");
    }
    let conffiles = std::fs::read_to_string(control.join("conffiles")).unwrap();
    assert!(conffiles.lines().any(|l| l == "/etc/acquire/acquire.toml"));
    assert_stripped(&root.join("usr/bin/acquire"));
    assert_stripped(&root.join("usr/bin/calibrate"));
    let version = run(Command::new(root.join("usr/bin/calibrate")).arg("--version"));
    assert!(String::from_utf8_lossy(&version.stdout).starts_with("calibrate "));
    check_unit(&root, scratch.path());
    check_not_enabled(&root, &control);
    let (uid, gid) = configure(&root, &control);
    check_service_user_access(&root, uid, gid);
}

//! Both binaries follow the command-line conventions: help that fits the terminal, shell
//! completions and man pages made from the same definitions, `-q`, `NO_COLOR`, a closing
//! summary, `-` for standard output, and errors that name the flag that fixes them.

use crate::common::{calibrate, d1, fixture, robot_file, stderr};
use std::process::Command;

fn binaries() -> [&'static str; 2] {
    [
        crate::common::bin("acquire"),
        crate::common::bin("calibrate"),
    ]
}

#[test]
fn help_fits_80_columns() {
    for bin in binaries() {
        for flag in ["-h", "--help", "compensate --help", "plan --help"] {
            let args: Vec<&str> = flag.split(' ').collect();
            let out = Command::new(bin)
                .args(&args)
                .env("COLUMNS", "80")
                .output()
                .unwrap();
            if !out.status.success() {
                continue; // a subcommand the other binary has
            }
            let text = String::from_utf8_lossy(&out.stdout);
            let wide: Vec<&str> = text.lines().filter(|l| l.chars().count() > 80).collect();
            assert!(
                wide.is_empty(),
                "{bin} {flag}: lines over 80 columns: {wide:#?}"
            );
            assert!(
                !text.contains("[possible values: ,"),
                "{bin} {flag}: {text}"
            );
        }
    }
    let short = Command::new(binaries()[1])
        .arg("-h")
        .output()
        .unwrap()
        .stdout;
    let long = Command::new(binaries()[1])
        .arg("--help")
        .output()
        .unwrap()
        .stdout;
    assert!(short.len() < long.len(), "-h is the short help");
}

#[test]
fn completions_and_man_pages_are_generated() {
    let dir = tempfile::tempdir().unwrap();
    for bin in binaries() {
        let name = std::path::Path::new(bin)
            .file_name()
            .unwrap()
            .to_str()
            .unwrap();
        for shell in ["bash", "zsh", "fish"] {
            let out = Command::new(bin)
                .args(["completions", shell])
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{name} completions {shell}: {}",
                stderr(&out)
            );
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(
                text.contains(name) && text.contains("compensate") == (name == "calibrate"),
                "{name} {shell}"
            );
            if shell == "bash" {
                let script = dir.path().join(format!("{name}.bash"));
                std::fs::write(&script, text.as_bytes()).unwrap();
                let check = Command::new("bash")
                    .arg("-n")
                    .arg(&script)
                    .output()
                    .unwrap();
                assert!(
                    check.status.success(),
                    "{name}: bash -n: {}",
                    stderr(&check)
                );
            }
        }
        let man = dir.path().join(format!("man-{name}"));
        let out = Command::new(bin).arg("man").arg(&man).output().unwrap();
        assert!(out.status.success(), "{name} man: {}", stderr(&out));
        let page = std::fs::read_to_string(man.join(format!("{name}.1"))).unwrap();
        assert!(
            page.starts_with(".ie") || page.contains(".TH"),
            "{name}.1 is roff"
        );
        assert!(page.contains(&name.to_uppercase()) || page.contains(name));
        assert!(
            !man.join(format!("{name}-help.1")).exists(),
            "no page for help"
        );
    }
    let man = dir.path().join("man-calibrate");
    assert!(man.join("calibrate-compensate.1").exists());
}

/// Standard error on a terminal (a pseudo-terminal made by `script`) is coloured, and is
/// not with `NO_COLOR=1`.
#[test]
fn no_color_is_honoured_on_a_terminal() {
    for bin in binaries() {
        let run = |no_color: bool| {
            let mut cmd = Command::new("script");
            cmd.args(["-qec", &format!("{bin} --no-such-flag"), "/dev/null"]);
            if no_color {
                cmd.env("NO_COLOR", "1");
            } else {
                cmd.env_remove("NO_COLOR");
            }
            let out = cmd
                .output()
                .expect("script (util-linux) runs a command on a pty");
            String::from_utf8_lossy(&out.stdout).into_owned()
        };
        let coloured = run(false);
        assert!(coloured.contains("no-such-flag"), "{coloured}");
        assert!(
            coloured.contains('\u{1b}'),
            "{bin}: a terminal gets colour: {coloured:?}"
        );
        let plain = run(true);
        assert!(plain.contains("no-such-flag"), "{plain}");
        assert!(!plain.contains('\u{1b}'), "{bin}: NO_COLOR=1: {plain:?}");
    }
}

#[test]
fn quiet_leaves_results_only_and_a_run_ends_with_a_summary() {
    let d1 = d1();
    let out = calibrate(&[d1.to_str().unwrap(), "--split", "blocks"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("calibrate: lm (") && last.contains(" -> ") && last.contains("8 folds"),
        "{err}"
    );
    assert!(err.contains("warning"), "D1 has warnings: {err}");
    let quiet = calibrate(&[d1.to_str().unwrap(), "--split", "blocks", "-q"]);
    assert!(quiet.status.success());
    assert_eq!(stderr(&quiet), "", "-q: nothing on standard error");
    // The same results (the tables but for their timings; the headline compared here).
    let headline = |o: &std::process::Output| {
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        text.lines()
            .rfind(|l| l.starts_with("Expected "))
            .map(str::to_string)
    };
    assert!(headline(&out).is_some());
    assert_eq!(headline(&quiet), headline(&out), "-q keeps the results");
}

#[test]
fn a_dash_writes_an_output_to_standard_output() {
    let d1 = d1();
    let out = calibrate(&[d1.to_str().unwrap(), "--output", "-"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    let robot = cablecal_model::robot::RobotFile::parse(&text, "stdout").unwrap();
    assert_eq!(robot.joints.len(), 6);
    assert!(!std::path::Path::new("-").exists(), "no file named -");
    let both = calibrate(&[d1.to_str().unwrap(), "--output", "-", "--json"]);
    assert_eq!(both.status.code(), Some(2));
    assert!(stderr(&both).contains("--json"), "{}", stderr(&both));
}

#[test]
fn a_tracker_export_without_its_mapping_names_the_flag() {
    let tracker = fixture("ipa-ur10-tracker/measurements_joint_configurations.csv");
    let out = calibrate(&[
        tracker.to_str().unwrap(),
        "--robot",
        &robot_file("ur10.toml"),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--mapping FILE"), "{}", stderr(&out));
}

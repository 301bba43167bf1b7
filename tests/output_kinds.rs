//! One output policy for both binaries, checked on every kind of output they write (review
//! items 3, 10, 11, 12 and 18, and the principles): each kind is asked to write onto
//! one of its inputs, over an existing file with and without `--force`, through a planted
//! symbolic link, into a missing directory, into a read-only one and onto a full disk.
//! Nothing is lost, no half file or temporary is left, and the exit code is 2 (refused
//! before any work) or 1 (the write failed), with the path named.

use crate::common::{Tmpfs, calibrate, d1, stderr, temporaries_in};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs a command that writes its output at the path, with `--force` or not.
type Writes = Box<dyn Fn(&Path, bool) -> Output>;

/// One kind of output: the command that writes it at a target.
struct Kind {
    name: &'static str,
    /// The input the output could be written onto, if the command has a file input.
    input: Option<PathBuf>,
    run: Writes,
}

fn run(bin: &str, args: &[&str], target: &Path, force: bool) -> Output {
    let mut c = Command::new(bin);
    c.args(args).arg(target);
    if force {
        c.arg("--force");
    }
    c.output().expect("the binary runs")
}

/// `calibrate INPUT ... FLAG TARGET`.
fn calibrate_kind(name: &'static str, input: &Path, flag: &'static str) -> Kind {
    let input_s = input.to_str().unwrap().to_string();
    Kind {
        name,
        input: Some(input.to_path_buf()),
        run: Box::new(move |t, f| run(crate::common::bin("calibrate"), &[&input_s, flag], t, f)),
    }
}

/// The inputs every kind reads, made once in `dir`: the RobotCali data, a calibrated robot
/// file, targets to compensate and a short simulated log.
fn inputs(dir: &Path) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let data = dir.join("d1.csv");
    std::fs::copy(d1(), &data).unwrap();
    let robot = dir.join("cal.toml");
    let out = calibrate(&[data.to_str().unwrap(), "--output", robot.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let targets = dir.join("targets.csv");
    std::fs::write(&targets, "name,q1,q2,q3,q4,q5,q6\np1,10,20,10,0,30,0\n").unwrap();
    let log = dir.join("run.mcap");
    let out = Command::new(crate::common::bin("acquire"))
        .args(["--sim", "--points", "3", "--no-progress", "-q", "--output"])
        .arg(&log)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    (data, robot, targets, log)
}

fn kinds(dir: &Path) -> Vec<Kind> {
    let (data, robot, targets, log) = inputs(dir);
    let mut kinds = vec![
        calibrate_kind("calibrate --output", &data, "--output"),
        calibrate_kind("calibrate --output-urdf", &data, "--output-urdf"),
        calibrate_kind("calibrate --nominal-urdf", &data, "--nominal-urdf"),
        calibrate_kind("calibrate --export-points", &data, "--export-points"),
    ];
    kinds.push(Kind {
        name: "calibrate --synthetic --write-data",
        input: None,
        run: Box::new(|t, f| {
            let args = ["--synthetic", "60", "--split", "none", "--write-data"];
            run(crate::common::bin("calibrate"), &args, t, f)
        }),
    });
    for flag in ["--csv", "--rapid"] {
        let (r, tg) = (robot.to_str().unwrap().to_string(), targets.clone());
        kinds.push(Kind {
            name: if flag == "--csv" {
                "calibrate compensate --csv"
            } else {
                "calibrate compensate --rapid"
            },
            input: Some(targets.clone()),
            run: Box::new(move |t, f| {
                let args = ["compensate", "--robot", &r, tg.to_str().unwrap(), flag];
                run(crate::common::bin("calibrate"), &args, t, f)
            }),
        });
    }
    kinds.push(Kind {
        name: "acquire plan --export",
        input: None,
        run: Box::new(|t, f| {
            let args = ["plan", "--sim", "-n", "5", "--export"];
            run(crate::common::bin("acquire"), &args, t, f)
        }),
    });
    let l = log.to_str().unwrap().to_string();
    kinds.push(Kind {
        name: "acquire export-ros2",
        input: Some(log.clone()),
        run: Box::new(move |t, f| run(crate::common::bin("acquire"), &["export-ros2", &l], t, f)),
    });
    kinds
}

/// The target's name for a kind: the extension the command expects.
fn target_name(kind: &Kind) -> &'static str {
    match kind.name {
        n if n.ends_with("urdf") => "out.urdf",
        n if n.ends_with("--rapid") => "Out.mod",
        n if n.ends_with("--output") => "out.toml",
        n if n.contains("export-ros2") => "out.mcap",
        _ => "out.csv",
    }
}

fn assert_exit(kind: &Kind, out: &Output, code: i32, names: &Path) {
    let text = stderr(out);
    assert_eq!(out.status.code(), Some(code), "{}: {text}", kind.name);
    let name = names.file_name().unwrap().to_string_lossy();
    assert!(
        text.contains(&*name),
        "{}: {name} not named: {text}",
        kind.name
    );
}

#[test]
fn every_output_kind_keeps_inputs_old_files_and_link_targets_whole() {
    let dir = tempfile::tempdir().unwrap();
    let kinds = kinds(dir.path());
    for kind in &kinds {
        let work = tempfile::tempdir().unwrap();
        let target = work.path().join(target_name(kind));
        // Onto its own input: refused, the input unchanged, with or without --force.
        if let Some(input) = &kind.input {
            let before = std::fs::read(input).unwrap();
            for force in [false, true] {
                let out = (kind.run)(input, force);
                assert_exit(kind, &out, 2, input);
                assert_eq!(std::fs::read(input).unwrap(), before, "{}", kind.name);
            }
        }
        // Over an old file: refused without --force, replaced whole with it.
        std::fs::write(&target, "old").unwrap();
        let out = (kind.run)(&target, false);
        assert_exit(kind, &out, 2, &target);
        assert!(stderr(&out).contains("--force"), "{}", kind.name);
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        let out = (kind.run)(&target, true);
        assert!(out.status.success(), "{}: {}", kind.name, stderr(&out));
        assert_ne!(std::fs::read_to_string(&target).unwrap_or_default(), "old");
        // Through a planted link: the link is replaced, what it pointed at is kept.
        let victim = work.path().join("victim");
        std::fs::write(&victim, "keep me").unwrap();
        std::fs::remove_file(&target).unwrap();
        std::os::unix::fs::symlink(&victim, &target).unwrap();
        let out = (kind.run)(&target, false);
        assert_exit(kind, &out, 2, &target);
        let out = (kind.run)(&target, true);
        assert!(out.status.success(), "{}: {}", kind.name, stderr(&out));
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
        assert!(std::fs::symlink_metadata(&target).unwrap().is_file());
        // Into a directory that does not exist: refused before any work.
        let nowhere = work.path().join("missing").join(target_name(kind));
        let out = (kind.run)(&nowhere, true);
        assert_exit(kind, &out, 2, &nowhere);
        assert!(!work.path().join("missing").exists());
        assert_eq!(
            temporaries_in(work.path()),
            Vec::<String>::new(),
            "{}",
            kind.name
        );
    }
}

/// Onto a full disk (an old file there, `--force`) every kind fails with exit 1 naming the
/// path, and the old file is whole; into a read-only directory every kind is refused before
/// any work (even as root, which may write anywhere else). Needs root to mount; skipped
/// elsewhere.
#[test]
fn every_output_kind_on_a_full_or_read_only_disk_fails_naming_it_and_loses_nothing() {
    let Some(probe) = Tmpfs::mount("size=64k") else {
        eprintln!("cannot mount a tmpfs here: skipped");
        return;
    };
    drop(probe);
    let dir = tempfile::tempdir().unwrap();
    for kind in &kinds(dir.path()) {
        let full = Tmpfs::mount("size=64k").expect("mounted once already");
        let target = full.path().join(target_name(kind));
        std::fs::write(&target, "old").unwrap();
        full.fill();
        let out = (kind.run)(&target, true);
        assert_exit(kind, &out, 1, &target);
        assert_eq!(
            std::fs::read_to_string(&target).unwrap(),
            "old",
            "{}",
            kind.name
        );
        assert_eq!(
            temporaries_in(full.path()),
            Vec::<String>::new(),
            "{}",
            kind.name
        );

        let read_only = Tmpfs::mount("size=64k,ro").expect("mounted once already");
        let target = read_only.path().join(target_name(kind));
        let out = (kind.run)(&target, true);
        assert_exit(kind, &out, 2, &target);
        assert!(stderr(&out).contains("cannot write in"), "{}", kind.name);
    }
}

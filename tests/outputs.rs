//! `calibrate`'s outputs (review items 3 and 11): an output that is one of the inputs, by
//! another name or a link too, is refused before any work and the input is left as it
//! was; a write that fails leaves neither half a file nor a temporary one.

use crate::common::{Tmpfs, calibrate, d1, robot_file, stderr, temporaries_in};
use std::path::Path;

#[test]
fn an_output_onto_an_input_is_refused_and_the_input_kept() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("cell.csv");
    std::fs::copy(d1(), &data).unwrap();
    let link = dir.path().join("same-cell.csv");
    std::fs::hard_link(&data, &link).unwrap();
    let before = std::fs::read(&data).unwrap();
    for (flag, target) in [
        ("--export-points", &data),
        ("--output", &link),
        ("--output-urdf", &data),
    ] {
        let out = calibrate(&[data.to_str().unwrap(), flag, target.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{flag}: {}", stderr(&out));
        assert!(
            stderr(&out).contains(flag) && stderr(&out).contains("input"),
            "{}",
            stderr(&out)
        );
        assert_eq!(
            std::fs::read(&data).unwrap(),
            before,
            "{flag}: the input changed"
        );
    }
    let robot = dir.path().join("robot.toml");
    std::fs::copy(robot_file("irb120.toml"), &robot).unwrap();
    let out = calibrate(&[
        data.to_str().unwrap(),
        "--robot",
        robot.to_str().unwrap(),
        "--output",
        robot.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

#[test]
fn compensate_never_writes_its_module_over_the_program_it_read() {
    let dir = tempfile::tempdir().unwrap();
    let module = dir.path().join("Cell.mod");
    let program = "MODULE Cell\n  CONST jointtarget p1:=[[10,20,-10,5,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\nENDMODULE\n";
    std::fs::write(&module, program).unwrap();
    let robot = robot_file("irb120.toml");
    for flag in ["--rapid", "--csv"] {
        let out = calibrate(&[
            "compensate",
            "--robot",
            &robot,
            module.to_str().unwrap(),
            flag,
            module.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{flag}: {}", stderr(&out));
        assert_eq!(
            std::fs::read_to_string(&module).unwrap(),
            program,
            "{flag}: the program changed"
        );
    }
    let fixed = dir.path().join("CellCompensated.mod");
    let out = calibrate(&[
        "compensate",
        "--robot",
        &robot,
        module.to_str().unwrap(),
        "--rapid",
        fixed.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(std::fs::read_to_string(&fixed).unwrap().contains("p1"));
}

#[test]
fn a_failed_write_leaves_no_half_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let d1 = d1();
    // A directory where the robot file should go: refused before the work (it was a failed
    // rename after it), even with --force.
    let target = dir.path().join("calibrated.toml");
    std::fs::create_dir(&target).unwrap();
    for force in [false, true] {
        let mut args = vec![d1.to_str().unwrap(), "--output", target.to_str().unwrap()];
        args.extend(force.then_some("--force"));
        let out = calibrate(&args);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(
            stderr(&out).contains("calibrated.toml: is a directory"),
            "{}",
            stderr(&out)
        );
        assert!(target.is_dir());
        assert_eq!(temporaries_in(dir.path()), Vec::<String>::new());
    }
    // An old file is kept without --force, and replaced whole with it.
    let file = dir.path().join("robot.toml");
    std::fs::write(&file, "old").unwrap();
    let out = calibrate(&[d1.to_str().unwrap(), "--output", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("exists; give --force"),
        "{}",
        stderr(&out)
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "old");
    let out = calibrate(&[
        d1.to_str().unwrap(),
        "--output",
        file.to_str().unwrap(),
        "--force",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(cablecal_model::robot::RobotFile::parse(&text, "robot.toml").is_ok());
    assert_eq!(temporaries_in(dir.path()), Vec::<String>::new());
}

/// On a full disk the old output survives whole (review item 11: a failed write used to
/// truncate it first). Runs where the test may mount a tmpfs (root); skipped elsewhere.
#[test]
fn a_full_disk_keeps_the_old_output_whole() {
    let Some(disk) = Tmpfs::mount("size=32k") else {
        eprintln!("cannot mount a tmpfs here: skipped");
        return;
    };
    let points = disk.path().join("points.csv");
    std::fs::write(&points, "old\n").unwrap();
    disk.fill();
    let d1 = d1();
    let out = calibrate(&[
        d1.to_str().unwrap(),
        "--export-points",
        points.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("points.csv"), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(&points).unwrap(),
        "old\n",
        "the old file was cut"
    );
    assert_eq!(temporaries_in(disk.path()), Vec::<String>::new());
}

/// `--report DIR` replaces a symbolic link planted in DIR instead of writing through it
/// (review item 18): the file the link pointed at is left as it was.
#[test]
fn a_report_does_not_write_through_a_planted_link() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    std::fs::create_dir(&report).unwrap();
    let victim = dir.path().join("victim.txt");
    std::fs::write(&victim, "keep me").unwrap();
    std::os::unix::fs::symlink(&victim, report.join("residuals.svg")).unwrap();
    let d1 = d1();
    // A directory that holds files already is refused without --force.
    let out = calibrate(&[d1.to_str().unwrap(), "--report", report.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("holds files already"),
        "{}",
        stderr(&out)
    );
    let args = [
        d1.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--force",
    ];
    let out = calibrate(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
    let written = std::fs::symlink_metadata(report.join("residuals.svg")).unwrap();
    assert!(written.is_file(), "the link was replaced by the plot");
    let svg = std::fs::read_to_string(report.join("residuals.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(60)]);
    assert_eq!(temporaries_in(&report), Vec::<String>::new());
}

/// `acquire export-ros2` onto a full disk leaves no partial bag, so the rerun with room is
/// not refused (review item 12); an existing bag is still refused. Runs where a tmpfs can
/// be mounted.
#[test]
fn a_failed_bag_export_leaves_nothing_and_the_rerun_works() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let run =
        crate::acquire_run::acquire(&["--sim", "--points", "3", "--output", log.to_str().unwrap()]);
    assert!(run.status.success(), "{}", stderr(&run));
    let Some(disk) = Tmpfs::mount("size=32k") else {
        eprintln!("cannot mount a tmpfs here: skipped");
        return;
    };
    disk.fill();
    let bag = disk.path().join("run.bag.mcap");
    let out =
        crate::acquire_run::acquire(&["export-ros2", log.to_str().unwrap(), bag.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("run.bag.mcap"), "{}", stderr(&out));
    let left: Vec<_> = std::fs::read_dir(disk.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != "filler")
        .collect();
    assert!(left.is_empty(), "a partial file was left: {left:?}");
    let roomy = dir.path().join("run.bag.mcap");
    let out = crate::acquire_run::acquire(&[
        "export-ros2",
        log.to_str().unwrap(),
        roomy.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let again = crate::acquire_run::acquire(&[
        "export-ros2",
        log.to_str().unwrap(),
        roomy.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert!(stderr(&again).contains("exists"), "{}", stderr(&again));
}

/// Files written whole get the mode a plain write gives them (0666 less the umask, or the
/// replaced file's own), not the temporary file's private 0600, which would hide a
/// calibrated robot file from the service user and the group.
#[test]
fn outputs_get_the_mode_a_plain_write_would_give() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = tempfile::tempdir().unwrap();
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    let plain = dir.path().join("plain");
    std::fs::write(&plain, "x").unwrap();
    let d1 = d1();
    let fresh = dir.path().join("fresh.toml");
    let out = calibrate(&[d1.to_str().unwrap(), "--output", fresh.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(mode(&fresh), mode(&plain));
    let old = dir.path().join("old.csv");
    std::fs::write(&old, "old").unwrap();
    std::fs::set_permissions(&old, std::fs::Permissions::from_mode(0o640)).unwrap();
    let args = [
        d1.to_str().unwrap(),
        "--export-points",
        old.to_str().unwrap(),
        "--force",
    ];
    let out = calibrate(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(mode(&old), 0o640);
}

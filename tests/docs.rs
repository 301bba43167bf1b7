//! Every command in a shell block of README.md and docs/ is checked, so that no example
//! goes stale: `calibrate` commands whose inputs are all files of the repository run in
//! full (in a scratch directory, so that their outputs land there); every other `acquire`
//! and `calibrate` command has its subcommand, flags and values parsed (`--help` appended:
//! clap validates every argument before it); every path into the repository that a command
//! names exists; and the by-hand install steps for `/etc/acquire` run into a scratch
//! directory. A command of any other program must be one the list below knows.

use crate::common::{assert_service_user_reads_only, root_with_setpriv, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// One command of a shell block, and where it is.
#[derive(Debug, Clone)]
struct DocCommand {
    place: String,
    words: Vec<String>,
}

/// The files whose shell blocks are checked.
fn documents() -> Vec<PathBuf> {
    let mut files = vec![repo().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The commands of the ```sh and ```sh-cell blocks of `text`: comments dropped, `&&` chains
/// split, redirections dropped, `sudo` and environment assignments stripped.
fn commands_of(text: &str, file: &str) -> Vec<DocCommand> {
    let mut out = Vec::new();
    let mut in_shell = None;
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if let Some(info) = trimmed.strip_prefix("```") {
            in_shell = match in_shell {
                None => Some(info.starts_with("sh")),
                Some(_) => None,
            };
            continue;
        }
        if in_shell != Some(true) {
            continue;
        }
        let code = trimmed.split(" #").next().unwrap_or("").trim();
        for part in code.split("&&") {
            let part = part.split('>').next().unwrap_or("");
            let words: Vec<String> = part
                .split_whitespace()
                .skip_while(|w| *w == "sudo" || (w.contains('=') && !w.starts_with('-')))
                .map(str::to_string)
                .collect();
            if !words.is_empty() {
                out.push(DocCommand {
                    place: format!("{file}:{}", n + 1),
                    words,
                });
            }
        }
    }
    out
}

fn all_commands() -> Vec<DocCommand> {
    documents()
        .iter()
        .flat_map(|p| {
            let name = p.strip_prefix(repo()).unwrap().display().to_string();
            commands_of(&std::fs::read_to_string(p).unwrap(), &name)
        })
        .collect()
}

/// The binary and arguments of an `acquire` or `calibrate` command, also when written
/// as `cargo run --release --bin NAME -- ARGS`.
fn our_binary(words: &[String]) -> Option<(&'static str, Vec<String>)> {
    let bin = |name: &str| match name {
        "acquire" => Some(crate::common::bin("acquire")),
        "calibrate" => Some(crate::common::bin("calibrate")),
        _ => None,
    };
    if words.first().map(String::as_str) == Some("cargo")
        && words.get(1).map(String::as_str) == Some("run")
    {
        let at = words.iter().position(|w| w == "--bin")?;
        let rest = words
            .iter()
            .position(|w| w == "--")
            .map_or(words.len(), |i| i + 1);
        return Some((bin(&words[at + 1])?, words[rest..].to_vec()));
    }
    Some((bin(words.first()?)?, words[1..].to_vec()))
}

/// The words that name a path into the repository.
fn repo_paths(words: &[String]) -> Vec<&String> {
    const TOP: [&str; 9] = [
        "fixtures/",
        "config/",
        "tests/",
        "benches/",
        "packaging/",
        "docs/",
        "crates/",
        "drivers/",
        "src/",
    ];
    words
        .iter()
        .filter(|w| TOP.iter().any(|t| w.starts_with(t)))
        .collect()
}

/// Programs whose commands are only checked for the repository paths they name.
const OTHER_PROGRAMS: [&str; 10] = [
    "cargo",
    "benches/robot_time/run.sh",
    "drivers/fuzz/run-readers",
    "python3",
    "target/pyenv/bin/python",
    "dpkg",
    "install",
    "systemctl",
    "systemd-sysusers",
    "packaging/build-deb",
];

#[test]
fn every_documented_command_is_current() {
    let scratch = tempfile::tempdir().unwrap();
    for top in ["fixtures", "config"] {
        std::os::unix::fs::symlink(repo().join(top), scratch.path().join(top)).unwrap();
    }
    let full = std::env::var_os("CABLECAL_DOCS_FULL").is_some_and(|v| v == "1");
    let commands = all_commands();
    assert!(commands.len() > 30, "{} commands found", commands.len());
    let mut ran = 0;
    // What commands that need a cell write: a later command reading it needs the cell too.
    let mut made_by_cell: Vec<String> = Vec::new();
    for c in &commands {
        for p in repo_paths(&c.words) {
            let exists = if p.contains('*') {
                let dir = repo().join(Path::new(p).parent().unwrap());
                dir.is_dir()
            } else {
                repo().join(p).exists()
            };
            assert!(exists, "{}: {p} does not exist", c.place);
        }
        let Some((bin, args)) = our_binary(&c.words) else {
            let program = c.words[0].as_str();
            assert!(
                OTHER_PROGRAMS.contains(&program) || program.starts_with("RUSTC_"),
                "{}: a command of {program}, which this check does not know",
                c.place
            );
            continue;
        };
        if needs_a_cell(&args) || args.iter().any(|a| made_by_cell.contains(a)) {
            made_by_cell.extend(outputs_of(&args));
        }
        let cell = args.iter().any(|a| made_by_cell.contains(a));
        let mut cmd = Command::new(bin);
        cmd.args(&args);
        if runs_in_full(&args, full) && !cell {
            // A documented run's outputs are refused if they exist (without --force): each
            // run starts afresh, as on a reader's first go.
            for o in outputs_of(&args) {
                let _ = std::fs::remove_file(scratch.path().join(o));
            }
            if let Some(i) = args.iter().position(|a| a == "--report") {
                let _ = std::fs::remove_dir_all(scratch.path().join(&args[i + 1]));
            }
            cmd.current_dir(scratch.path());
            ran += 1;
        } else {
            cmd.arg("--help");
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}: {:?}: {}",
            c.place,
            c.words,
            stderr(&out)
        );
    }
    assert!(ran >= 3, "only {ran} commands ran in full");
}

/// Whether a command runs in full here. By default: `calibrate` on files of the
/// repository (or `--synthetic`), writing only into the scratch directory, and not the
/// minute-long comparisons of every method (`--method all`, `--repeats`), whose flags are
/// parsed instead. With `CABLECAL_DOCS_FULL=1` (the docs script,
/// `CABLECAL_DOCS_FULL=1 cargo test --release --test integration docs`): every command
/// that needs no cell, in the documents' order, so that a log one command records is the
/// input of the next.
fn runs_in_full(args: &[String], full: bool) -> bool {
    if full {
        return !needs_a_cell(args);
    }
    let first = args.first().map(String::as_str).unwrap_or("");
    let slow = args.iter().any(|a| a == "--repeats")
        || args.windows(2).any(|w| w[0] == "--method" && w[1] == "all");
    let inputs_in_repo = args
        .iter()
        .take_while(|a| !a.starts_with('-'))
        .all(|a| repo().join(a).is_file());
    let writes_here = args
        .iter()
        .filter(|a| a.contains('.') && !a.starts_with('-'))
        .all(|f| repo().join(f).is_file() || !f.contains('/'));
    (first.starts_with("fixtures/") || first == "--synthetic")
        && inputs_in_repo
        && writes_here
        && !slow
}

/// The files a command writes (`--output`, `--export`, `--output-urdf`, ...).
fn outputs_of(args: &[String]) -> Vec<String> {
    const FILES: [&str; 7] = [
        "--output",
        "--export",
        "--export-points",
        "--nominal-urdf",
        "--write-data",
        "--rapid",
        "--csv",
    ];
    args.windows(2)
        .filter(|w| FILES.contains(&w[0].as_str()) || w[0].starts_with("--output-"))
        .map(|w| w[1].clone())
        .collect()
}

/// A command that needs a real cell, a file of the user's, or runs until stopped.
fn needs_a_cell(args: &[String]) -> bool {
    const CELL: [&str; 8] = [
        "/etc/",
        "my.toml",
        "~",
        "sim-robot",
        "sim-indicator",
        "indicator",
        "robot",
        "--resume",
    ];
    const THEIRS: [&str; 2] = ["targets.csv", "plan.mod"];
    args.iter()
        .any(|a| CELL.iter().any(|c| a.starts_with(c)) || THEIRS.contains(&a.as_str()))
}

/// The by-hand install steps for `/etc/acquire` (docs/commissioning.md), run into a
/// scratch directory with a numeric group standing in for `acquire`, then checked as an
/// unprivileged user of that group: it reads the configuration and the password file and
/// can write neither. Runs where the test is root and `setpriv` exists.
#[test]
fn the_by_hand_install_steps_work_for_a_non_root_service_user() {
    if !root_with_setpriv() {
        eprintln!("needs root and setpriv: skipped");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let etc = dir.path().join("etc-acquire");
    let gid = 48213;
    let steps: Vec<String> = all_commands()
        .into_iter()
        .filter(|c| c.place.starts_with("docs/commissioning.md") && c.words[0] == "install")
        .map(|c| c.words.join(" "))
        .filter(|s| s.contains("/etc/acquire"))
        .map(|s| {
            s.replace("/etc/acquire", etc.to_str().unwrap())
                .replace("-g acquire", &format!("-g {gid}"))
        })
        .collect();
    assert!(steps.len() >= 3, "{steps:?}");
    for step in &steps {
        let out = Command::new("sh")
            .arg("-c")
            .arg(step)
            .current_dir(repo())
            .output()
            .unwrap();
        assert!(out.status.success(), "{step}: {}", stderr(&out));
    }
    assert_service_user_reads_only(&etc, gid, gid);
}

#[test]
fn the_readme_stays_short_and_starts_with_the_two_commands() {
    let text = std::fs::read_to_string(repo().join("README.md")).unwrap();
    assert!(
        text.lines().count() <= 200,
        "README.md: {} lines",
        text.lines().count()
    );
    let first = commands_of(&text, "README.md");
    assert!(
        first[0].words.join(" ").contains("--bin acquire -- --sim"),
        "{:?}",
        first[0]
    );
    let ci = std::fs::read_to_string(repo().join(".ci/run")).unwrap();
    let test_line = text
        .lines()
        .find(|l| l.contains("cargo test --workspace --locked"))
        .unwrap();
    for step in [
        "pip install -q -r tests/independent/requirements.txt",
        "cargo-deb@3.8.0",
        "cargo test --workspace --locked",
    ] {
        assert!(
            test_line.contains(step) && ci.contains(step),
            "{step}: README and .ci/run"
        );
    }
}

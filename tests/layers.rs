//! The layering the folder names promise, checked: within each crate the top-level modules
//! import each other without a cycle and only downwards; and the calibration core and the
//! `calibrate` binary's package depend, through any chain of crates, on no async runtime,
//! HTTP or TLS crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

mod uses;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level modules of a crate's `src` and, for each, the others its code names
/// (read from its `use` trees and paths, see [`uses`]).
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let uses = uses::uses_of_crate(src);
    uses::unit_graph(&uses, &uses::units(&uses, &[]))
}

/// A cycle in `graph`, if there is one.
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(k) = path.iter().position(|p| p == n) {
            return Some(path[k..].to_vec());
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for next in &graph[n] {
            if let Some(c) = visit(next, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|n| visit(n, graph, &mut Vec::new(), &mut done))
}

/// A module and the modules of its crate it may use.
type Rule = (&'static str, &'static [&'static str]);

#[test]
fn the_modules_of_every_crate_form_a_layered_graph() {
    let expected: [(&str, &[Rule]); 5] = [
        ("model", &[("kinematics", &["robot"])]),
        (
            "log",
            &[
                ("records", &["foxglove", "measure"]),
                ("foxglove", &[]),
                ("reader", &["measure", "records", "validate"]),
                ("validate", &[]),
            ],
        ),
        (
            "core",
            &[
                ("report", &["calib", "schema"]),
                ("input", &[]),
                ("schema", &[]),
            ],
        ),
        ("daemon", &[("sim", &["cell", "error"]), ("cell", &[])]),
        (
            "export",
            &[
                ("urdf", &[]),
                ("rapid_name", &[]),
                ("joints_csv", &[]),
                ("rapid", &["rapid_name"]),
            ],
        ),
    ];
    for (krate, rules) in expected {
        let graph = module_graph(&root().join("crates").join(krate).join("src"));
        assert_eq!(cycle(&graph), None, "{krate}: {graph:?}");
        for (module, allowed) in rules {
            let uses = &graph[*module];
            let extra: Vec<&String> = uses
                .iter()
                .filter(|u| !allowed.contains(&u.as_str()))
                .collect();
            assert!(
                extra.is_empty(),
                "{krate}::{module} reaches up to {extra:?}"
            );
        }
    }
    // The detector itself finds a cycle.
    let looped: BTreeMap<String, BTreeSet<String>> = [
        ("a".to_string(), BTreeSet::from(["b".to_string()])),
        ("b".to_string(), BTreeSet::from(["a".to_string()])),
    ]
    .into();
    assert!(cycle(&looped).is_some());
}

/// What the solvers may use of the calibration core: plain numerics, nothing of the
/// domain (parameters, measurement models, points).
const SOLVERS_MAY_USE: [&str; 1] = ["calib::normal"];

/// Edges of the calibration core that break its layering today, each to be removed by the
/// step that removes it. Empty since the solvers see the problem only through their own
/// `RowModel` trait; an entry listed here that no longer holds fails the check.
const KNOWN_DEBT: [(&str, &str); 0] = [];

/// The submodules of `calib` in the crate under `src`, and what is wrong with their graph:
/// a cycle, or a solver that uses the domain (beyond `debt`).
fn calib_problems(src: &Path, debt: &[(&str, &str)]) -> Vec<String> {
    let uses = uses::uses_of_crate(src);
    let graph = uses::unit_graph(&uses, &uses::units(&uses, &["calib"]));
    let inside = |name: &String| name.starts_with("calib::");
    let calib: BTreeMap<String, BTreeSet<String>> = graph
        .into_iter()
        .filter(|(k, _)| inside(k))
        .map(|(k, v)| (k, v.into_iter().filter(inside).collect()))
        .collect();
    let mut problems = Vec::new();
    if let Some(c) = cycle(&calib) {
        problems.push(format!("a cycle: {}", c.join(" -> ")));
    }
    let solve = calib.get("calib::solve").cloned().unwrap_or_default();
    for to in &solve {
        let owed = debt.contains(&("calib::solve", to.as_str()));
        if !SOLVERS_MAY_USE.contains(&to.as_str()) && !owed {
            problems.push(format!("calib::solve uses the domain module {to}"));
        }
    }
    for (from, to) in debt {
        if !calib.get(*from).is_some_and(|t| t.contains(*to)) {
            problems.push(format!(
                "{from} no longer uses {to}: drop it from KNOWN_DEBT"
            ));
        }
    }
    problems
}

#[test]
fn the_calibration_core_has_no_cycle_and_its_solvers_know_no_new_domain_type() {
    let problems = calib_problems(&root().join("crates/core/src"), &KNOWN_DEBT);
    assert!(problems.is_empty(), "{problems:#?}");
}

/// Writes a small crate: `files` as (path under src, text).
fn fake_crate(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (path, text) in files {
        let file = dir.path().join(path);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(file, text).unwrap();
    }
    dir
}

#[test]
fn the_layers_check_finds_a_cycle_and_a_solver_that_reaches_into_the_domain() {
    let clean = [
        ("lib.rs", "pub mod calib;"),
        (
            "calib/mod.rs",
            "pub mod params;\npub mod residual;\npub mod solve;\npub mod normal;",
        ),
        ("calib/normal.rs", "pub struct Normal;"),
        ("calib/params.rs", "pub struct Layout;"),
        (
            "calib/residual.rs",
            "use super::{params::{self, Layout as L}};\npub fn f(_: &L) {}",
        ),
        (
            "calib/solve/mod.rs",
            "pub mod lm;\nuse crate::calib::normal::*;\n\
             #[cfg(test)]\nmod tests { use crate::calib::params::Layout; }",
        ),
        (
            "calib/solve/lm.rs",
            "pub fn step() { let _ = super::super::normal::Normal; }",
        ),
    ];
    let ok = fake_crate(&clean);
    assert_eq!(calib_problems(ok.path(), &[]), Vec::<String>::new());
    // A cycle through a path in an expression (`crate::...` inside a function).
    let mut looped = clean.to_vec();
    looped[3] = (
        "calib/params.rs",
        "pub struct Layout;\nfn g() { crate::calib::residual::f(&Layout) }",
    );
    let problems = calib_problems(fake_crate(&looped).path(), &[]);
    assert!(
        problems.iter().any(|p| p.starts_with("a cycle")),
        "{problems:?}"
    );
    // A solver that names a domain type, through an inline module and `super`.
    let mut reaching = clean.to_vec();
    reaching[6] = (
        "calib/solve/lm.rs",
        "mod inner { pub fn h() { let _ = super::super::super::params::Layout; } }",
    );
    let problems = calib_problems(fake_crate(&reaching).path(), &[]);
    assert_eq!(
        problems,
        ["calib::solve uses the domain module calib::params"]
    );
    // A debt that was paid is reported.
    let problems = calib_problems(ok.path(), &[("calib::solve", "calib::params")]);
    assert_eq!(problems.len(), 1, "{problems:?}");
}

/// The dependency closure of `package` in Cargo.lock (all features of the workspace
/// unified, so a superset of what `cargo tree -p package` shows).
fn closure(lock: &toml::Value, package: &str) -> BTreeSet<String> {
    let packages = lock["package"].as_array().unwrap();
    let deps = |name: &str| -> Vec<String> {
        packages
            .iter()
            .filter(|p| p["name"].as_str() == Some(name))
            .flat_map(|p| {
                p.get("dependencies")
                    .and_then(|d| d.as_array())
                    .cloned()
                    .unwrap_or_default()
            })
            .map(|d| d.as_str().unwrap().split(' ').next().unwrap().to_string())
            .collect()
    };
    let mut seen = BTreeSet::new();
    let mut todo = vec![package.to_string()];
    while let Some(p) = todo.pop() {
        if seen.insert(p.clone()) {
            todo.extend(deps(&p));
        }
    }
    seen
}

#[test]
fn the_calibration_core_builds_without_a_runtime_network_or_tls() {
    let lock: toml::Value =
        toml::from_str(&std::fs::read_to_string(root().join("Cargo.lock")).unwrap()).unwrap();
    for package in ["cablecal-core", "cablecal-model", "cablecal-log"] {
        let deps = closure(&lock, package);
        assert!(
            deps.contains("nalgebra") || deps.contains("mcap"),
            "{package}: {deps:?}"
        );
        for banned in ["tokio", "reqwest", "rustls", "hyper", "tokio-serial"] {
            assert!(!deps.contains(banned), "{package} depends on {banned}");
        }
    }
    // The daemon does depend on them: the check sees through the chain.
    assert!(closure(&lock, "cablecal-daemon").contains("tokio"));
}

/// The packages `cargo tree -p package` lists (normal and build dependencies, as a user's
/// build of that package compiles them).
fn cargo_tree(package: &str) -> BTreeSet<String> {
    let edges = [
        "-e",
        "normal,build",
        "--prefix",
        "none",
        "--locked",
        "--offline",
    ];
    crate::common::cargo(&[&["tree", "-p", package][..], &edges].concat())
        .lines()
        .filter_map(|l| l.split(' ').next())
        .map(str::to_string)
        .collect()
}

#[test]
fn building_calibrate_builds_no_runtime_network_or_tls() {
    let calibrate = cargo_tree("calibrate");
    assert!(calibrate.contains("cablecal-core"), "{calibrate:?}");
    for banned in ["tokio", "reqwest", "rustls", "hyper", "tokio-serial"] {
        assert!(!calibrate.contains(banned), "calibrate builds {banned}");
    }
    // The daemon's package does build them: the check reads the real tree.
    let acquire = cargo_tree("acquire");
    assert!(acquire.contains("tokio") && acquire.contains("reqwest"));
}

/// The last line of the test module that starts at line `i` (a `#[cfg(test)]` before a
/// `mod name {`), if one does: rustfmt's layout closes it at its own indentation.
fn test_module_end(lines: &[&str], i: usize) -> Option<usize> {
    let opens = lines
        .get(i + 1)
        .is_some_and(|n| n.trim_start().starts_with("mod ") && n.ends_with('{'));
    if lines[i].trim() != "#[cfg(test)]" || !opens {
        return None;
    }
    let indent = lines[i].len() - lines[i].trim_start().len();
    let end =
        (i + 2..lines.len()).find(|&k| lines[k].len() == indent + 1 && lines[k].ends_with('}'));
    Some(end.unwrap_or(lines.len()))
}

/// Functions (outside test modules and test files) longer than `limit` lines, as
/// (lines, file, line, name). Relies on rustfmt's layout: a function ends at the first
/// line that is its own indentation followed by `}`.
fn long_functions(dir: &Path, limit: usize) -> Vec<(usize, String, usize, String)> {
    let mut files = Vec::new();
    sources(dir, &mut files);
    let mut out = Vec::new();
    for f in files
        .iter()
        .filter(|f| !f.to_string_lossy().ends_with("_tests.rs"))
    {
        let text = std::fs::read_to_string(f).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let mut i = 0;
        while i < lines.len() {
            let l = lines[i];
            let indent = l.len() - l.trim_start().len();
            let closing = |from: usize| {
                (from..lines.len())
                    .find(|&k| lines[k].len() == indent + 1 && lines[k].ends_with('}'))
            };
            if let Some(end) = test_module_end(&lines, i) {
                i = end + 1;
                continue;
            }
            let t = l.trim_start();
            let t = t
                .strip_prefix("pub ")
                .or_else(|| t.strip_prefix("pub(crate) "))
                .or_else(|| t.strip_prefix("pub(super) "))
                .unwrap_or(t);
            let t = t
                .strip_prefix("async ")
                .or_else(|| t.strip_prefix("const "))
                .unwrap_or(t);
            if let Some(rest) = t.strip_prefix("fn ") {
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                let open =
                    (i..lines.len()).find(|&k| lines[k].ends_with('{') || lines[k].ends_with(';'));
                if let Some(open) = open.filter(|&k| lines[k].ends_with('{')) {
                    let end = closing(open + 1).unwrap_or(lines.len());
                    if end - i + 1 > limit {
                        out.push((end - i + 1, f.display().to_string(), i + 1, name));
                    }
                    i = open + 1;
                    continue;
                }
            }
            i += 1;
        }
    }
    out
}

#[test]
fn no_function_outside_tests_is_longer_than_60_lines() {
    for dir in ["src", "crates", "drivers"] {
        let found: Vec<_> = long_functions(&root().join(dir), 60)
            .into_iter()
            .filter(|(_, f, _, _)| {
                !f.contains("/tests/") && !f.contains("/fuzz/") && !f.contains("/benches/")
            })
            .collect();
        assert!(found.is_empty(), "{found:#?}");
    }
    // The scanner sees a long function.
    let dir = tempfile::tempdir().unwrap();
    let body: String = (0..60).map(|k| format!("    let _x{k} = {k};\n")).collect();
    std::fs::write(dir.path().join("a.rs"), format!("fn long() {{\n{body}}}\n")).unwrap();
    assert_eq!(long_functions(dir.path(), 60).len(), 1);
    let body: String = (0..58).map(|k| format!("    let _x{k} = {k};\n")).collect();
    std::fs::write(dir.path().join("a.rs"), format!("fn long() {{\n{body}}}\n")).unwrap();
    assert!(long_functions(dir.path(), 60).is_empty());
}

/// Where the measurement kinds are named (outside tests): the one file that maps each kind
/// to its facts. Everything else asks a kind's facts (the model's dispatch its reading,
/// the input's inference its mapping).
const KINDS_NAMED_IN: [&str; 1] = ["crates/core/src/calib/measurement/mod.rs"];

/// Whether `rest` (what follows `Measurement::`) starts with a variant's name: upper camel
/// case (`Cable`, `BallBar`), not an associated constant (`ALL`) or function (`parse`).
fn names_a_variant(rest: &str) -> bool {
    let name: String = rest
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric())
        .collect();
    name.starts_with(|c: char| c.is_ascii_uppercase())
        && name.chars().any(|c| c.is_ascii_lowercase())
}

/// Lines (outside test modules) of the files under `dir` that name a measurement kind
/// (`Measurement::` and a variant, such as `Measurement::Cable`), as (file, line).
fn kinds_named(dir: &Path) -> Vec<(String, usize)> {
    let mut files = Vec::new();
    sources(dir, &mut files);
    let mut out = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let mut i = 0;
        while i < lines.len() {
            if let Some(end) = test_module_end(&lines, i) {
                i = end + 1;
                continue;
            }
            let named = lines[i]
                .match_indices("Measurement::")
                .any(|(at, m)| names_a_variant(&lines[i][at + m.len()..]));
            if named {
                out.push((f.display().to_string(), i + 1));
            }
            i += 1;
        }
    }
    out
}

#[test]
fn measurement_kinds_are_named_only_where_they_are_listed() {
    let root = root();
    let mut found = Vec::new();
    for dir in ["src", "crates", "drivers"] {
        found.extend(kinds_named(&root.join(dir)).into_iter().filter(|(f, _)| {
            let f = Path::new(f)
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .to_string();
            !KINDS_NAMED_IN.contains(&f.as_str())
                && !f.contains("/tests/")
                && !f.contains("/benches/")
        }));
    }
    assert!(
        found.is_empty(),
        "a kind flag outside the dispatch: {found:#?}"
    );
    // The scanner sees a kind named in code, and not in a test module.
    let dir = tempfile::tempdir().unwrap();
    let code = "fn f(m: Measurement) -> bool {\n    m != Measurement::Cable\n}\n\
                const KINDS: [Measurement; 4] = Measurement::ALL;\n";
    let tests = "#[cfg(test)]\nmod tests {\n    const K: Measurement = Measurement::Pose;\n}\n";
    std::fs::write(dir.path().join("a.rs"), format!("{code}{tests}")).unwrap();
    assert_eq!(
        kinds_named(dir.path()),
        vec![(dir.path().join("a.rs").display().to_string(), 2)]
    );
}

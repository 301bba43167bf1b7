//! The binary's own smoke test (the behaviour is tested by the workspace's `tests/`, which
//! drives this binary): it starts, names itself and refuses a bad command line with exit
//! code 2. Having an integration test also makes `cargo test --workspace` build the binary
//! before any test runs.

use std::process::Command;

#[test]
fn it_names_its_version_and_refuses_an_unknown_flag_with_exit_code_2() {
    let bin = env!("CARGO_BIN_EXE_acquire");
    let version = Command::new(bin).arg("--version").output().unwrap();
    assert!(version.status.success());
    let text = String::from_utf8_lossy(&version.stdout);
    assert!(text.starts_with("acquire "), "{text}");
    let bad = Command::new(bin).arg("--no-such-flag").output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--no-such-flag"));
}

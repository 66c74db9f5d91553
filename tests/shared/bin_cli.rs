// Shared by agent/, plant/ and coordinator/ `tests/cli.rs` (each defines `BIN` and `EXTRA`):
// the process can be started by hand, its documented flags exist, and bad input is a clear
// one-line error, not a panic. Having an integration test also makes cargo build the binary
// for the end-to-end tests in `tests/`.

#[test]
fn documented_flags_exist() {
    let o = std::process::Command::new(BIN).arg("--help").output().unwrap();
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    for flag in ["--run-id", "--scenario", "--dir", "--step-timeout-ms", "--startup-timeout-ms", "--pin-cpu", "--spin-us"] {
        assert!(help.contains(flag), "{flag} missing from --help");
    }
}

#[test]
fn missing_scenario_is_a_clear_error() {
    let o = std::process::Command::new(BIN)
        .args(["--run-id", "cli-test", "--scenario", "/nonexistent/s.toml", "--dir"])
        .arg(std::env::temp_dir())
        .args(EXTRA)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("s.toml") && !err.contains("panicked"), "{err}");
}

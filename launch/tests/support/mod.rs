//! What the end-to-end tests of `swarm` share: scratch directories, running the built binary,
//! reading JSON. Each test file uses a subset.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub const SWARM: &str = env!("CARGO_BIN_EXE_swarm");

/// A fresh, empty directory `swarm-<suite>-<tag>-<pid>` under the temp dir.
pub fn scratch(suite: &str, tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swarm-{suite}-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `swarm args…` to completion with stdin closed.
pub fn swarm(args: &[&str]) -> Output {
    Command::new(SWARM)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("spawn swarm")
}

/// Runs `swarm args…` like [`swarm`] and asserts it exited 0, showing its stderr if not.
pub fn swarm_ok(args: &[&str]) -> Output {
    let o = swarm(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Parses a JSON file, naming it on failure.
pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A run directory's `summary.json`.
pub fn summary(dir: &Path) -> serde_json::Value {
    json(&dir.join("summary.json"))
}

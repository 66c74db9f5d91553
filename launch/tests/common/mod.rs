//! What the end-to-end tests of `swarm` share: scratch directories, running the built binary,
//! reading JSON. Each test file uses a subset.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub mod wire;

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

/// The words of `line`, as arguments (no argument of these tests contains a space).
pub fn words(line: &str) -> Vec<&str> {
    line.split_whitespace().collect()
}

/// Runs `swarm <line> --out <out>` like [`swarm`].
pub fn swarm_into(out: &Path, line: &str) -> Output {
    let mut args = words(line);
    args.extend(["--out", out.to_str().expect("a UTF-8 path")]);
    swarm(&args)
}

/// Runs `swarm <line> --out <out>` like [`swarm_ok`].
pub fn swarm_ok_into(out: &Path, line: &str) -> Output {
    let o = swarm_into(out, line);
    assert!(o.status.success(), "{line}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Runs `swarm run --quiet <args>` in process into `d/in` and across processes into `d/mp`;
/// asserts that both succeed, with the same trajectory and the same broadcasts sent, and that
/// the multi-process run completed. Returns the summaries (in-process, multi-process).
pub fn both_modes(d: &Path, args: &[&str]) -> (serde_json::Value, serde_json::Value) {
    let (a, b) = (d.join("in"), d.join("mp"));
    for (mode, out, extra) in [("in-process", &a, Some("--in-process")), ("multi-process", &b, None)] {
        let mut full = vec!["run", "--quiet", "--out", out.to_str().unwrap()];
        full.extend(extra);
        full.extend_from_slice(args);
        let o = swarm(&full);
        assert!(
            o.status.success(),
            "{mode} {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let (si, sm) = (summary(&a), summary(&b));
    assert_eq!(
        si["trajectory_sha256"], sm["trajectory_sha256"],
        "{args:?}: multi-process and in-process trajectories differ"
    );
    assert_eq!(
        si["messages"]["broadcasts_sent"], sm["messages"]["broadcasts_sent"],
        "{args:?}"
    );
    assert_eq!(sm["status"], "completed", "{sm}");
    (si, sm)
}

/// Asserts that the multi-process run of summary `s` received every broadcast sent.
pub fn every_broadcast_received(s: &serde_json::Value) {
    let m = &s["messages"];
    assert_eq!(m["broadcasts_sent"], m["broadcasts_received_by_coordinator"], "{m}");
}

/// Per UAV of summary `s`: its agent was alive at the end.
pub fn alive(s: &serde_json::Value) -> Vec<bool> {
    s["uavs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|u| u["alive"].as_bool().unwrap())
        .collect()
}

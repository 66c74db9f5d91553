//! The IPC floor — the coordinator, the plant and the agents with their null work
//! (`--null-work`), launched by `swarm bench --floor-run` as `swarm run` launches them —
//! carries the broadcast hops it is told to. Needs the workspace's binaries next to this
//! package's (`cargo build --workspace`, or `cargo test --workspace`).

use std::path::PathBuf;
use std::process::{Command, Output};

// The encoded sizes of real messages, shared with `swarm bench`'s tests.
#[path = "../../launch/tests/common/wire.rs"]
mod wire;

/// `swarm`, next to `swarm-coordinator`.
fn swarm() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_BIN_EXE_swarm-coordinator")).with_file_name("swarm");
    assert!(
        p.exists(),
        "{} is missing: build the workspace's binaries first (cargo build --workspace)",
        p.display()
    );
    p
}

/// `swarm bench --floor-run` with `args`.
fn floor(args: &[&str]) -> Output {
    Command::new(swarm())
        .args(["bench", "--floor-run"])
        .args(args)
        .output()
        .expect("swarm runs")
}

fn run(args: &[&str]) -> serde_json::Value {
    let o = floor(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(out.lines().last().expect("a result line")).expect("JSON")
}

/// Broadcasts published by `n` agents every `every` steps over steps `0..steps`.
fn published(n: u64, every: u64, steps: u64) -> u64 {
    (0..steps)
        .map(|k| (1..=n).filter(|id| (k + id) % every == 0).count() as u64)
        .sum()
}

/// A floor of `n` agents on a ring, `per` to an agent process, each broadcasting every `every`
/// steps, over `warmup + steps` steps.
struct Hops {
    n: u64,
    per: u64,
    every: u64,
    warmup: u64,
    steps: u64,
}

impl Hops {
    /// Runs it and checks that the coordinator counted every broadcast published (it reads the
    /// senders of each step after the next release, and every service once more at the end).
    fn counted(&self) -> serde_json::Value {
        let args = format!(
            "--agents {} --agents-per-process {} --steps {} --warmup {} --topology ring --broadcast-every {}",
            self.n, self.per, self.steps, self.warmup, self.every
        );
        let v = run(&args.split_whitespace().collect::<Vec<_>>());
        let got = v["broadcasts"].as_u64().unwrap();
        assert_eq!(got, published(self.n, self.every, self.warmup + self.steps), "{v}");
        assert_eq!(v["agents_per_process"], self.per, "{v}");
        v
    }
}

#[test]
fn counts_every_broadcast_it_publishes() {
    let v = Hops {
        n: 4,
        per: 1,
        every: 5,
        warmup: 20,
        steps: 100,
    }
    .counted();
    assert_eq!(v["broadcast_every"], 5);
    assert_eq!(v["topology"], "Ring");
    // Its samples are as long as a real agent's (the run tag's varint takes 1–10 bytes).
    let ([lo_c, lo_b, _], [hi_c, hi_b, _]) = (wire::real_lens(0, 1), wire::real_lens(u64::MAX, 1));
    let (c, b) = (
        v["control_bytes"].as_u64().unwrap() as usize,
        v["broadcast_bytes"].as_u64().unwrap() as usize,
    );
    assert!((lo_c..=hi_c).contains(&c) && (lo_b..=hi_b).contains(&b), "{v}");
    assert!(c > 300, "a control carries the row's telemetry: {v}");
}

#[test]
fn no_broadcasts_by_default_and_bad_graphs_are_refused() {
    let v = run(&["--agents", "3", "--steps", "50", "--warmup", "0", "--topology", "star"]);
    assert_eq!(v["broadcasts"], 0);
    let o = floor(&["--agents", "3", "--topology", "edges"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("edges"));
}

#[test]
fn bad_sizes_are_refused_in_one_line_before_anything_starts() {
    for args in [["--agents", "0"], ["--agents", "5000"], ["--steps", "0"]] {
        let o = floor(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.starts_with("error: --agents must be in 1..=1000"),
            "{args:?}: {err}"
        );
        assert!(o.stdout.is_empty(), "{args:?}: no result line");
    }
}

#[test]
fn agents_grouped_per_process_carry_the_same_hops() {
    // 7 agents, 3 per process: processes of 3, 3 and 1 agents; every agent still publishes on
    // its own broadcast service, and the plant still gets one control per agent and step.
    Hops {
        n: 7,
        per: 3,
        every: 4,
        warmup: 10,
        steps: 60,
    }
    .counted();
    // One process hosting them all.
    let v = run(&[
        "--agents",
        "5",
        "--agents-per-process",
        "5",
        "--steps",
        "30",
        "--warmup",
        "0",
    ]);
    assert_eq!(
        (v["agents_per_process"].as_u64(), v["steps"].as_u64()),
        (Some(5), Some(30)),
        "{v}"
    );
    for k in ["0", "8"] {
        let o = floor(&["--agents", "7", "--agents-per-process", k]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{k}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{k}: {err}");
        assert!(err.contains("--agents-per-process must be in 1..=7"), "{k}: {err}");
    }
}

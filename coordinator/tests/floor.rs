//! The IPC floor — the coordinator, the plant and the agents with their null work
//! (`--null-work`), launched by `swarm bench --floor-run` as `swarm run` launches them —
//! carries the broadcast hops it is told to. Needs the workspace's binaries next to this
//! package's (`cargo build --workspace`, or `cargo test --workspace`).

use std::path::PathBuf;
use std::process::{Command, Output};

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

#[test]
fn counts_every_broadcast_it_publishes() {
    let (n, every, warmup, steps) = (4u64, 5u64, 20u64, 100u64);
    let v = run(&[
        "--agents",
        "4",
        "--steps",
        "100",
        "--warmup",
        "20",
        "--topology",
        "ring",
        "--broadcast-every",
        "5",
    ]);
    let got = v["broadcasts"].as_u64().unwrap();
    // The coordinator reads the senders of each step after the next release, and every
    // service once more at the end: each broadcast is counted.
    assert_eq!(got, published(n, every, warmup + steps), "{v}");
    assert_eq!(v["broadcast_every"], 5);
    assert_eq!(v["topology"], "Ring");
    // Its samples are as long as a real agent's (the run tag's varint takes 1–10 bytes).
    let (lo, hi) = (real_lens(0), real_lens(u64::MAX));
    let (c, b) = (
        v["control_bytes"].as_u64().unwrap(),
        v["broadcast_bytes"].as_u64().unwrap(),
    );
    assert!((lo.0..=hi.0).contains(&c) && (lo.1..=hi.1).contains(&b), "{v}");
    assert!(c > 300, "a control carries the row's telemetry: {v}");
}

/// Encoded lengths of a real control and broadcast of agent 1 at step 1000 in run `run`.
fn real_lens(run: u64) -> (u64, u64) {
    use dstc_protocol::msg::{AgentMsg, ControlsMsg, Header};
    let mut buf = [0u8; 4096];
    let header = Header {
        run,
        step: 1000,
        sender: 1,
    };
    let c = ControlsMsg {
        header,
        controls: Default::default(),
        telemetry: Default::default(),
        violation: None,
    }
    .encode(&mut buf)
    .unwrap();
    let b = dstc_core::control::Broadcast {
        uav: 1,
        step: 1000,
        mask: 0b1111,
        values: [0.0; 4],
    };
    let bl = AgentMsg::broadcast(run, &b).encode(&mut buf).unwrap();
    (c as u64, bl as u64)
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
    let (n, every, warmup, steps) = (7u64, 4u64, 10u64, 60u64);
    let v = run(&[
        "--agents",
        "7",
        "--agents-per-process",
        "3",
        "--steps",
        "60",
        "--warmup",
        "10",
        "--topology",
        "ring",
        "--broadcast-every",
        "4",
    ]);
    assert_eq!(v["agents_per_process"], 3, "{v}");
    assert_eq!(
        v["broadcasts"].as_u64().unwrap(),
        published(n, every, warmup + steps),
        "{v}"
    );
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

//! `swarm-floor`: the IPC floor carries the broadcast hops it is told to.

use std::process::Command;

const FLOOR: &str = env!("CARGO_BIN_EXE_swarm-floor");

fn run(args: &[&str]) -> serde_json::Value {
    let o = Command::new(FLOOR).args(args).output().expect("swarm-floor runs");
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
    // The coordinator counts after each release: all but the last step's are in.
    let total = warmup + steps;
    assert!(
        (published(n, every, total - 1)..=published(n, every, total)).contains(&got),
        "{v}"
    );
    assert_eq!(v["broadcast_every"], 5);
    assert_eq!(v["topology"], "Ring");
}

#[test]
fn no_broadcasts_by_default_and_bad_graphs_are_refused() {
    let v = run(&["--agents", "3", "--steps", "50", "--warmup", "0", "--topology", "star"]);
    assert_eq!(v["broadcasts"], 0);
    let o = Command::new(FLOOR).args(["--topology", "edges"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("edges"));
}

//! Golden trajectories: `trajectory_sha256` of a fixed set of runs, recorded before the protocol
//! was rewritten as sans-IO roles with drivers, must not move by one bit in either mode.
//!
//! The set covers the paper scenario, every mechanism, a ring of 100, a random graph of 1000,
//! and the fault paths (kill, kill with restart, message loss, two kills in a ring). A change
//! that moves a hash on purpose (a model fix) records the new value here and says why.

use swarm_tests::*;

/// `(name, arguments of swarm run, trajectory_sha256)` of the cases with arguments of their own.
const GOLDEN: &[(&str, &[&str], &str)] = &[
    (
        "paper",
        &[],
        "7e49f30d5d386ef8c9a71613f0e1ccc6223c85c95e237745afc23bfd979116e9",
    ),
    (
        "ring100",
        &["--agents", "100", "--topology", "ring"],
        "577115a341f5d97f105c8ecf1cb14654c2a45131e7fb1bc0e4a91cf8c3a29789",
    ),
    (
        "random1000-5s",
        &["--agents", "1000", "--topology", "random", "--t-end", "5"],
        "6eb2c3ad2901b077ff97247215b09faa14a10ddd18278ff4e910119e930ec985",
    ),
    (
        "kill",
        &["--kill", "2@12"],
        "117c1e1e29f369bf10c34031184b2b2b8bbca409b2a8fa89f5a33b038f9e1137",
    ),
    (
        "kill-restart",
        &["--kill", "2@12", "--restart", "2@15"],
        "71545774a9275a493c98f19d6758db31fd80fa2fbba16676508b82099d20e19b",
    ),
    (
        "drop",
        &["--drop", "0.3"],
        "f88425ff29e2b2dc27153a40c170ae67a96a86d9a4ce23c89eb2f3576f48c85b",
    ),
    (
        "ring10-two-kills",
        &[
            "--agents",
            "10",
            "--topology",
            "ring",
            "--t-end",
            "10",
            "--kill",
            "3@2",
            "--kill",
            "7@4",
        ],
        "6096ce4dc15e34420641f7eb9a0be92bdeba79f807ebe836b73496d78575fa2f",
    ),
];

/// `(mechanism, trajectory_sha256)`: the paper scenario flown for 10 s with each mechanism, the
/// case `<mechanism>-10s` (`--mechanism <mechanism> --t-end 10`).
const MECHANISMS_10S: &[(&str, &str)] = &[
    (
        "dstcm",
        "991606b9e6ab76f03f127e40851fb61a24612380519d2821257818f221d1287e",
    ),
    (
        "detcm",
        "2faabe9dde9a691a23a49d8c594c9e6b8068b7a9f1de27bb1ca4edc4296ff180",
    ),
    // At the paper's σ₁ SETCM fires only at t = 0, as DETCM does: the same trajectory.
    (
        "setcm",
        "2faabe9dde9a691a23a49d8c594c9e6b8068b7a9f1de27bb1ca4edc4296ff180",
    ),
    (
        "periodic",
        "badf84229bc3c0c705c3b4401fdf37305aa9894729322a019e9d89b16ddc5564",
    ),
    (
        "none",
        "a18ee6b4b45e693ae2f4ab43faf53dd27210f77f78e5fa6724057b0d6f6dca96",
    ),
];

/// Every golden case: [`GOLDEN`], then [`MECHANISMS_10S`].
fn cases() -> Vec<(String, Vec<&'static str>, &'static str)> {
    let own = GOLDEN
        .iter()
        .map(|&(name, args, sha)| (name.to_string(), args.to_vec(), sha));
    let mechanisms = MECHANISMS_10S
        .iter()
        .map(|&(m, sha)| (format!("{m}-10s"), vec!["--mechanism", m, "--t-end", "10"], sha));
    own.chain(mechanisms).collect()
}

/// Runs every golden case in `mode` (extra arguments of swarm run) and reports all that moved.
fn check_golden(tag: &str, mode: &[&str]) {
    require_binaries();
    let dir = Scratch::new(tag);
    let mut moved = Vec::new();
    let cases = cases();
    for (name, args, want) in &cases {
        let mut full: Vec<&str> = mode.to_vec();
        full.extend_from_slice(args);
        let run = swarm_run(&dir.join(name), &full);
        if !run.status.success() {
            moved.push(format!("{name}: the run failed\n{}", run.context()));
            continue;
        }
        let got = str_field(&run.summary, "trajectory_sha256");
        if got != *want {
            moved.push(format!("{name}: trajectory_sha256 {got}, recorded {want}"));
        }
        // Large runs leave hundreds of MB: free them as soon as the hash is read.
        let _ = std::fs::remove_dir_all(dir.join(name));
    }
    assert!(
        moved.is_empty(),
        "{} of {} golden runs moved:\n{}",
        moved.len(),
        cases.len(),
        moved.join("\n")
    );
}

#[test]
fn golden_trajectories_in_process() {
    check_golden("golden-in", &["--in-process"]);
}

#[test]
fn golden_trajectories_multi_process() {
    check_golden("golden-multi", &[]);
}

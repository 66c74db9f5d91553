//! Scale: 1000 UAVs on a random connected graph for 5 s across processes (several agents per
//! process), bit-identical to the in-process run; memory per agent reported.

use std::path::Path;
use std::process::{Command, Stdio};

mod support;
use support::{scratch, SWARM};

fn run(args: &[&str], out: &Path) -> serde_json::Value {
    let o = Command::new(SWARM)
        .arg("run")
        .args(args)
        .args(["--quiet", "--out", out.to_str().unwrap()])
        .stdin(Stdio::null())
        .output()
        .expect("spawn swarm");
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// Both modes; returns the multi-process summary after checking identity and counts.
fn both(d: &Path, args: &[&str]) -> serde_json::Value {
    let mut inp = vec!["--in-process"];
    inp.extend_from_slice(args);
    let si = run(&inp, &d.join("in"));
    // The in-process trajectory is only needed for its hash.
    let _ = std::fs::remove_file(d.join("in/trajectory.csv"));
    let sm = run(args, &d.join("mp"));
    assert_eq!(sm["status"], "completed");
    assert_eq!(
        si["trajectory_sha256"], sm["trajectory_sha256"],
        "{args:?}: trajectories differ"
    );
    assert_eq!(si["messages"]["broadcasts_sent"], sm["messages"]["broadcasts_sent"]);
    assert_eq!(
        sm["messages"]["broadcasts_sent"],
        sm["messages"]["broadcasts_received_by_coordinator"]
    );
    sm
}

#[test]
fn hundred_uavs_ten_per_process_match_in_process() {
    let d = scratch("scale", "100");
    let s = both(
        &d,
        &[
            "--agents",
            "100",
            "--topology",
            "ring",
            "--t-end",
            "2",
            "--agents-per-process",
            "10",
        ],
    );
    let procs = s["processes"].as_array().unwrap();
    assert_eq!(procs.len(), 2 + 10, "coordinator, plant and 10 agent processes");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn thousand_uavs_on_a_random_graph_fly_five_seconds() {
    let d = scratch("scale", "1000");
    let s = both(
        &d,
        &[
            "--agents",
            "1000",
            "--topology",
            "random",
            "--seed",
            "3",
            "--t-end",
            "5",
        ],
    );
    assert_eq!(s["steps"], 1000);
    assert_eq!(s["constraints_held"], true);
    let procs = s["processes"].as_array().unwrap();
    let agent_kib: u64 = procs
        .iter()
        .filter(|p| p["name"].as_str().unwrap().starts_with("agent"))
        .map(|p| p["peak_rss_kib"].as_u64().unwrap())
        .sum();
    assert!(procs.len() < 1000, "agents are grouped: {} processes", procs.len());
    eprintln!(
        "N = 1000: {} processes, {:.0} µs/step, start-up {:.1} s, peak RSS {:.0} KiB per agent",
        procs.len(),
        s["timing"]["us_per_step"].as_f64().unwrap(),
        s["timing"]["startup_s"].as_f64().unwrap(),
        agent_kib as f64 / 1000.0
    );
    let _ = std::fs::remove_dir_all(&d);
}

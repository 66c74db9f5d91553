//! Scale: 1000 UAVs on a random connected graph for 5 s across processes (several agents per
//! process), bit-identical to the in-process run; memory per agent reported.

use std::path::Path;

mod common;
use common::{both_modes, every_broadcast_received, scratch, words};

/// Both modes (`common::both_modes`), every broadcast received; the multi-process summary.
fn both(d: &Path, line: &str) -> serde_json::Value {
    let (_, sm) = both_modes(d, &words(line));
    every_broadcast_received(&sm);
    sm
}

#[test]
fn hundred_uavs_ten_per_process_match_in_process() {
    let d = scratch("scale", "100");
    let s = both(&d, "--agents 100 --topology ring --t-end 2 --agents-per-process 10");
    let procs = s["processes"].as_array().unwrap();
    assert_eq!(procs.len(), 2 + 10, "coordinator, plant and 10 agent processes");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn thousand_uavs_on_a_random_graph_fly_five_seconds() {
    let d = scratch("scale", "1000");
    let s = both(&d, "--agents 1000 --topology random --seed 3 --t-end 5");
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

//! `--restart ID@T` end to end: a killed agent's new process takes its UAV back at a step
//! boundary, identically in the multi-process and the in-process run.

use std::path::Path;

mod common;
use common::{alive, every_broadcast_received, scratch, swarm, words};

/// Runs `args` in both modes (`common::both_modes`); the faults must match too, and every
/// broadcast sent be received. Returns the multi-process summary.
fn both_modes(d: &Path, args: &[&str]) -> serde_json::Value {
    let (si, sm) = common::both_modes(d, args);
    let (fi, fm) = (si["faults"].as_array().unwrap(), sm["faults"].as_array().unwrap());
    assert_eq!(fi.len(), fm.len(), "{fi:?} vs {fm:?}");
    for (fi, fm) in fi.iter().zip(fm) {
        for key in ["agent", "kind", "at_step", "rejoined_at_step"] {
            assert_eq!(fi[key], fm[key], "{key}");
        }
    }
    every_broadcast_received(&sm);
    sm
}

#[test]
fn restarted_agent_rejoins_and_reconverges_identically_in_both_modes() {
    let d = scratch("restart", "paper");
    let s = both_modes(&d, &["--kill", "2@12", "--restart", "2@15"]);
    let f = &s["faults"][0];
    assert_eq!(
        (
            f["agent"].as_u64(),
            f["at_step"].as_u64(),
            f["rejoined_at_step"].as_u64()
        ),
        (Some(2), Some(2400), Some(3000))
    );
    assert_eq!(alive(&s), [true, true, true]);
    assert_eq!(s["constraints_held"], true);

    // UAV 2's rows: no transform while dead, a fresh one from the rejoin (E at the envelope
    // midpoint, inside L < E < U), converged again one prescribed time after the rejoin.
    let text = std::fs::read_to_string(d.join("mp/trajectory.csv")).unwrap();
    let mut lines = text.lines();
    let h: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| h.iter().position(|c| *c == n).unwrap();
    let mut seen_rejoin = false;
    for line in lines {
        let r: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        if r[col("uav")] != 2.0 {
            continue;
        }
        let (k, t) = (r[col("step")] as u64, r[col("t")]);
        for (ch, tf) in [("velocity", 7.0), ("roll", 5.0), ("pitch", 5.0), ("yaw", 5.0)] {
            let (e, l, u) = (
                r[col(&format!("E_{ch}"))],
                r[col(&format!("L_{ch}"))],
                r[col(&format!("U_{ch}"))],
            );
            if (2400..3000).contains(&k) {
                assert!(e.is_nan(), "step {k}: the dead agent's transform is recorded");
                continue;
            }
            assert!(l < e && e < u, "step {k} {ch}: {l} < {e} < {u} fails");
            if k == 3000 {
                seen_rejoin = true;
                assert!((e - 0.5 * (l + u)).abs() < 1e-9, "{ch}: E starts at the midpoint");
            }
            if t >= 15.0 + tf + 0.5 {
                assert!(r[col(&format!("e_{ch}"))].abs() < 0.5, "UAV 2 {ch} at {t} s");
            }
        }
    }
    assert!(seen_rejoin);
    // The new agent broadcasts every channel at its origin, and nothing while dead.
    let trig = std::fs::read_to_string(d.join("mp/triggers.csv")).unwrap();
    let uav2: Vec<u64> = trig
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[2] == "2").then(|| f[0].parse().unwrap())
        })
        .collect();
    assert_eq!(uav2.iter().filter(|&&k| k == 3000).count(), 4);
    assert!(!uav2.iter().any(|&k| (2400..3000).contains(&k)));
    assert!(d.join("mp/logs/agent-2.restart-3000.log").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn two_restarts_at_one_boundary_and_a_second_kill_in_a_ring() {
    let d = scratch("restart", "ring");
    let plan = "--kill 3@1 --kill 4@1 --restart 3@2 --restart 4@2 --kill 3@4";
    let s = both_modes(&d, &words(&format!("--agents 10 --topology ring --t-end 6 {plan}")));
    let faults = s["faults"].as_array().unwrap();
    let got: Vec<(u64, u64, Option<u64>)> = faults
        .iter()
        .map(|f| {
            (
                f["agent"].as_u64().unwrap(),
                f["at_step"].as_u64().unwrap(),
                f["rejoined_at_step"].as_u64(),
            )
        })
        .collect();
    assert_eq!(got, [(3, 200, Some(400)), (4, 200, Some(400)), (3, 800, None)]);
    let a = alive(&s);
    assert!(!a[2] && a[3] && a.iter().filter(|x| **x).count() == 9);
    assert_eq!(s["constraints_held"], true);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_restart_plans_are_refused() {
    let d = scratch("restart", "bad");
    for args in [
        &["--restart", "2@15"][..],
        &["--kill", "2@12", "--restart", "2@12.005"],
        &["--kill", "2@12", "--kill", "2@13"],
        &["--kill", "2@12", "--restart", "2@15", "--restart", "2@20"],
        &["--kill", "2@12", "--restart", "2@40"],
        &["--step-timeout-ms", "50"],
    ] {
        let out = d.join("o");
        let mut a = vec!["run", "--quiet", "--out", out.to_str().unwrap()];
        a.extend_from_slice(args);
        let o = swarm(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}

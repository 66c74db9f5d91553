//! Closed-loop properties of the paper scenario (model.md §10, §12) for every mechanism.

use dstc_core::scenario::{Resolved, Scenario};
use dstc_core::sim::{Outcome, Trace};
use dstc_core::trigger::Registry;
use dstc_core::CHANNELS;
use dstc_protocol::run_in_process;

fn paper(mechanism: &str) -> Resolved {
    Scenario {
        mechanism: mechanism.parse().expect("a mechanism name"),
        ..Scenario::default()
    }
    .resolve()
    .expect("paper scenario resolves")
}

fn run(r: &Resolved) -> Trace {
    let mut trace = Trace::new(r);
    let res = run_in_process(r, &[], &mut trace, |_| {}).expect("in-memory run");
    assert_eq!(res.outcome, Outcome::Completed);
    trace
}

/// Prescribed times `T_f` of §5.5, in channel order.
const T_F: [f64; 4] = [7.0, 5.0, 5.0, 5.0];

#[test]
fn every_mechanism_keeps_the_constraints_and_the_prescribed_time() {
    for mech in Registry::builtin().names() {
        let r = paper(mech);
        let trace = run(&r);
        assert_eq!(trace.rows.len() as u64, (r.steps + 1) * 3);
        for (k, uav, _, tel) in &trace.rows {
            let t = *k as f64 * r.scenario.dt;
            for c in 0..4 {
                assert!(
                    tel.lower[c] < tel.big_e[c] && tel.big_e[c] < tel.upper[c],
                    "{mech}: UAV {uav} {} left L < E < U at t = {t}",
                    CHANNELS[c]
                );
                if t >= T_F[c] && t < 18.0 {
                    assert!(
                        tel.e[c].abs() < 0.5,
                        "{mech}: UAV {uav} {} |e| = {} ≥ 0.5 at t = {t}",
                        CHANNELS[c],
                        tel.e[c].abs()
                    );
                }
            }
        }
        let m = trace.metrics.finish();
        for (i, chs) in m.iter().enumerate() {
            for (c, x) in chs.iter().enumerate() {
                let what = format!("{mech}: UAV {} {}", i + 1, CHANNELS[c]);
                assert_eq!(x.violations, 0, "{what}");
                match mech {
                    "dstcm" => {
                        assert!((15..=300).contains(&x.triggers), "{what}: {} triggers", x.triggers);
                        assert_eq!(
                            x.monitoring, x.triggers,
                            "{what}: self-triggered ⇒ monitoring = triggers"
                        );
                        assert!(x.min_interval_s.unwrap() >= r.scenario.dt, "{what}");
                    }
                    "periodic" => assert_eq!((x.triggers, x.monitoring), (r.steps, r.steps), "{what}"),
                    "setcm" | "detcm" => {
                        assert_eq!(x.monitoring, r.steps, "{what}");
                        // Spec §9.4 finding: with σ₁ = 0.001 they fire only at t = 0.
                        assert_eq!(x.triggers, 1, "{what}");
                    }
                    "none" => assert_eq!((x.triggers, x.monitoring), (0, 0), "{what}"),
                    // Any other registered mechanism: the constraint and prescribed-time checks above.
                    _ => {}
                }
            }
        }
        if mech == "none" {
            assert!(trace.broadcasts.is_empty());
        }
    }
}

#[test]
fn dstcm_is_as_accurate_as_periodic() {
    let d = run(&paper("dstcm")).metrics.finish();
    let p = run(&paper("periodic")).metrics.finish();
    for i in 0..3 {
        for c in 0..4 {
            let ratio = d[i][c].rmse / p[i][c].rmse;
            assert!(
                (ratio - 1.0).abs() <= 0.02,
                "UAV {} {}: RMSE {} vs periodic {}",
                i + 1,
                CHANNELS[c],
                d[i][c].rmse,
                p[i][c].rmse
            );
        }
    }
}

/// Spec §12 reference (UAV 2, DSTCM). Tolerances: ±10% on trigger counts, ±2% on RMSE and
/// ISE, Mp equal to the initial error (Table 2).
#[test]
fn lands_near_the_spec_reference() {
    let m = run(&paper("dstcm")).metrics.finish();
    let uav2 = &m[1];
    let events = [59.0, 67.0, 69.0, 66.0];
    let rmse = [0.886, 1.060, 1.096, 1.232];
    let ise = [23.55, 33.68, 36.04, 45.54];
    let mp = [3.0, 4.0, 4.2, 5.0];
    for c in 0..4 {
        let x = &uav2[c];
        let ch = CHANNELS[c];
        assert!(
            (x.triggers_window as f64 / events[c] - 1.0).abs() <= 0.10,
            "{ch}: {} events in 25 s vs {}",
            x.triggers_window,
            events[c]
        );
        assert_eq!(x.monitoring_window, x.triggers_window);
        assert!(
            (x.rmse / rmse[c] - 1.0).abs() <= 0.02,
            "{ch}: RMSE {} vs {}",
            x.rmse,
            rmse[c]
        );
        assert!(
            (x.tracking.ise / ise[c] - 1.0).abs() <= 0.02,
            "{ch}: ISE {} vs {}",
            x.tracking.ise,
            ise[c]
        );
        assert!(
            (x.tracking.mp - mp[c]).abs() < 1e-6,
            "{ch}: Mp {} vs |e(0)| = {}",
            x.tracking.mp,
            mp[c]
        );
        assert!(
            x.min_interval_s.unwrap() >= 0.14 - 1e-9,
            "{ch}: min interval {:?}",
            x.min_interval_s
        );
    }
}

#[test]
fn two_runs_are_bit_identical() {
    let r = paper("dstcm");
    let (a, b) = (run(&r), run(&r));
    assert_eq!(a.rows.len(), b.rows.len());
    for (x, y) in a.rows.iter().zip(b.rows.iter()) {
        let (sx, sy) = (x.2.to_array(), y.2.to_array());
        assert!(
            sx.iter().zip(sy.iter()).all(|(p, q)| p.to_bits() == q.to_bits()),
            "step {} UAV {}",
            x.0,
            x.1
        );
    }
    assert_eq!(a.broadcasts, b.broadcasts);
}

/// §9.1/§12: the idealised zero delay changes the metrics only in the 4th–5th digit.
#[test]
fn zero_delivery_delay_changes_little() {
    let one = run(&paper("dstcm")).metrics.finish();
    let zero = run(&Scenario {
        comm_delay_steps: 0,
        ..Scenario::default()
    }
    .resolve()
    .unwrap())
    .metrics
    .finish();
    for i in 0..3 {
        for c in 0..4 {
            let (a, b) = (&one[i][c], &zero[i][c]);
            assert!(
                (a.tracking.itae / b.tracking.itae - 1.0).abs() < 2e-3,
                "UAV {} {}: ITAE {} vs {}",
                i + 1,
                CHANNELS[c],
                a.tracking.itae,
                b.tracking.itae
            );
            assert!((a.rmse / b.rmse - 1.0).abs() < 1e-3);
            assert!(a.triggers.abs_diff(b.triggers) <= 2);
        }
    }
}

#[test]
fn larger_swarms_on_other_graphs_converge() {
    for (topology, n, seed) in [("ring", 10, 0), ("random", 30, 1), ("line", 5, 3), ("complete", 6, 0)] {
        let mut s = Scenario {
            agents: n,
            seed,
            t_end: 12.0,
            ..Scenario::default()
        };
        s.topology.kind = topology.parse().unwrap();
        let r = s.resolve().unwrap();
        let trace = run(&r);
        let m = trace.metrics.finish();
        assert!(m.iter().flatten().all(|x| x.violations == 0), "{topology}");
        for (k, uav, _, tel) in &trace.rows {
            let t = *k as f64 * r.scenario.dt;
            for c in 0..4 {
                if t >= T_F[c] {
                    assert!(
                        tel.e[c].abs() < 0.5,
                        "{topology} N={n}: UAV {uav} {} |e| = {} at t = {t}",
                        CHANNELS[c],
                        tel.e[c]
                    );
                }
            }
        }
    }
}

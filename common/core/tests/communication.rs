//! The scenarios where communication matters (model.md §15): with the commands known to a
//! leader only, `none` must fail and `periodic` must reach the accuracy of a swarm that knows
//! the commands, judged on the metric of §15.3.

use dstc_core::scenario::{Resolved, Scenario};
use dstc_core::sim::{Outcome, Trace};
use dstc_protocol::run_in_process;

/// §15.3: a run fails when its worst follower's velocity RMSE against the swarm's command is
/// more than this multiple of the same swarm's with every UAV knowing the command.
const FAILURE_FACTOR: f64 = 2.0;

fn shipped(file: &str) -> Scenario {
    let path = format!("{}/../../scenarios/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("a shipped scenario");
    Scenario::from_toml(&text, &path).expect("it parses")
}

fn with(mut s: Scenario, mechanism: &str) -> Resolved {
    s.mechanism = mechanism.parse().expect("a mechanism name");
    s.resolve().expect("it resolves")
}

fn run(r: &Resolved) -> Trace {
    let mut trace = Trace::new(r);
    let res = run_in_process(r, &[], &mut trace, |_| {}).expect("in-memory run");
    assert_eq!(res.outcome, Outcome::Completed, "{}", r.scenario.name);
    trace
}

/// The largest velocity RMSE (m/s, against the swarm's command) among the UAVs that are no
/// leaders, with its UAV.
fn worst_follower_rmse(r: &Resolved, trace: &Trace) -> (f64, u32) {
    let leaders = r
        .scenario
        .command_estimator
        .as_ref()
        .map_or(vec![1], |e| e.leaders.clone());
    let m = trace.metrics.finish();
    (1..=r.scenario.agents as u32)
        .filter(|id| !leaders.contains(id))
        .map(|id| (m[id as usize - 1][0].rmse, id))
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a })
}

fn check(file: &str) {
    let s = shipped(file);
    let known = Scenario {
        command_estimator: None,
        ..s.clone()
    };
    let r = with(known, "periodic");
    let (ceiling, _) = worst_follower_rmse(&r, &run(&r));
    let threshold = FAILURE_FACTOR * ceiling;
    for (mech, fails) in [("none", true), ("periodic", false)] {
        let r = with(s.clone(), mech);
        let (rmse, uav) = worst_follower_rmse(&r, &run(&r));
        assert_eq!(
            rmse > threshold,
            fails,
            "{file} {mech}: UAV {uav}'s velocity RMSE {rmse:.3} m/s against the threshold {threshold:.3} \
             (the known-command swarm's {ceiling:.3})"
        );
    }
}

#[test]
fn with_the_command_at_a_leader_only_none_fails_and_periodic_holds() {
    check("leader-command.toml");
}

#[test]
fn a_scripted_manoeuvre_at_a_leader_only_needs_the_messages() {
    check("leader-manoeuvre.toml");
}

/// Every UAV a leader: each tracks the true command. Under `periodic` (every channel sent at
/// every step anyway) and `none` (nothing ever sent) the estimates' own triggers add no message,
/// so the flight is the one without an estimator, bit for bit.
#[test]
fn an_estimator_whose_uavs_all_lead_changes_nothing_when_the_messages_stay() {
    let s = shipped("leader-command.toml");
    let mut all = s.clone();
    if let Some(e) = all.command_estimator.as_mut() {
        e.leaders = (1..=s.agents as u32).collect();
    }
    let without = Scenario {
        command_estimator: None,
        ..s
    };
    for mech in ["periodic", "none"] {
        let (a, b) = (run(&with(all.clone(), mech)), run(&with(without.clone(), mech)));
        assert_eq!(a.rows.len(), b.rows.len());
        for (x, y) in a.rows.iter().zip(&b.rows) {
            assert_eq!((x.0, x.1, x.2), (y.0, y.1, y.2), "{mech}");
            assert_eq!(x.3.e, y.3.e, "{mech}");
        }
        assert_eq!(a.broadcasts.len(), b.broadcasts.len(), "{mech}");
        assert!(a.broadcasts.iter().all(|b| b.command.is_some()));
        assert!(b.broadcasts.iter().all(|b| b.command.is_none()));
    }
}

/// The estimates are triggered signals of their own: under an event-triggered rule a follower
/// relays a change of command although its own tracking error hardly moves, so the command
/// reaches the end of the line.
#[test]
fn the_estimates_trigger_their_own_broadcasts() {
    let mut s = shipped("leader-command.toml");
    s.controller.trigger.sigma1 = 1e4;
    let r = with(s, "detcm");
    let trace = run(&r);
    let last = r.scenario.agents as u32;
    // After the speed command's change at 7 s, the last UAV of the line broadcasts again.
    let late = trace
        .broadcasts
        .iter()
        .filter(|b| b.uav == last && b.step as f64 * r.scenario.dt > 8.0)
        .count();
    assert!(late > 0, "UAV {last} never relayed the new command");
    let (rmse, uav) = worst_follower_rmse(&r, &trace);
    let none = with(r.scenario.clone(), "none");
    let (silent, _) = worst_follower_rmse(&none, &run(&none));
    assert!(rmse < 0.5 * silent, "UAV {uav}: {rmse} m/s against none's {silent}");
}

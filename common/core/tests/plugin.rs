//! Mechanisms defined here, outside the library, registered at run time and flown in-process:
//! the relative-threshold rule of docs/mechanisms.md, and one that reads its neighbours.

use dstc_core::scenario::{Resolved, Scenario, ScenarioError};
use dstc_core::sim::{Outcome, Trace};
use dstc_core::trigger::{
    Context, Entry, InvalidParam, Meta, NoParams, Registry, Toward, TriggerMechanism, TriggerOutcome, Weight,
};
use dstc_protocol::run_in_process;
use serde::{Deserialize, Serialize};
use std::sync::Mutex;

/// Fires when the signal has moved from its last broadcast by more than a fraction `ρ` of it
/// plus a floor `ε`: `|x − x̂| > ρ·|x̂| + ε`. Always fires at its first evaluation.
#[derive(Clone, Debug)]
struct RelThreshold {
    p: RelThresholdParams,
    first: bool,
}

/// `[mechanisms.relthreshold]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RelThresholdParams {
    /// `ρ`: relative threshold.
    rho: f64,
    /// `ε`: absolute floor (m/s for υ_V, deg/s for e_ω).
    eps: f64,
}

impl Default for RelThresholdParams {
    fn default() -> Self {
        Self { rho: 0.1, eps: 0.05 }
    }
}

impl TriggerMechanism for RelThreshold {
    const NAME: &'static str = "relthreshold";
    const META: Meta = Meta {
        display: "REL",
        summary: "relative threshold |x − x̂| > ρ|x̂| + ε",
        colour: [230, 120, 0],
        weight: Some(Weight {
            key: "rho",
            symbol: "ρ",
            more_messages: Toward::Smaller,
        }),
        consensus: true,
        params: &[("rho", "ρ ≥ 0, relative threshold"), ("eps", "ε > 0, absolute floor")],
    };
    type Params = RelThresholdParams;

    fn check(p: &RelThresholdParams) -> Result<(), InvalidParam> {
        if !(p.rho.is_finite() && p.rho >= 0.0) {
            return Err(InvalidParam::new("rho", format!("must be ≥ 0 (got {})", p.rho)));
        }
        if !(p.eps.is_finite() && p.eps > 0.0) {
            return Err(InvalidParam::new("eps", format!("must be > 0 (got {})", p.eps)));
        }
        Ok(())
    }

    fn new(p: &RelThresholdParams, _channel: usize, _dt: f64) -> Self {
        Self {
            p: p.clone(),
            first: true,
        }
    }

    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome {
        let fired = self.first || (cx.x - cx.held).abs() > self.p.rho * cx.held.abs() + self.p.eps;
        self.first = false;
        TriggerOutcome::monitored(fired)
    }
}

fn registry() -> Registry {
    Registry::builtin()
        .clone()
        .with(Entry::of::<RelThreshold>())
        .expect("a new name")
}

fn scenario(table: &str) -> Scenario {
    let text = format!("mechanism = \"relthreshold\"\nt_end = 8.0\n{table}");
    Scenario::from_toml(&text, "relthreshold.toml").expect("the scenario parses")
}

/// Per channel, the triggers and monitorings summed over the UAVs.
fn counts(r: &Resolved) -> ([u64; 4], [u64; 4], usize) {
    let mut trace = Trace::new(r);
    let res = run_in_process(r, &[], &mut trace, |_| {}).expect("in-memory run");
    assert_eq!(res.outcome, Outcome::Completed);
    let m = trace.metrics.finish();
    let (mut fired, mut monitored) = ([0; 4], [0; 4]);
    for uav in &m {
        for c in 0..4 {
            fired[c] += uav[c].triggers;
            monitored[c] += uav[c].monitoring;
        }
    }
    assert_eq!(
        fired.iter().sum::<u64>(),
        res.broadcasts_sent,
        "every trigger is a broadcast value"
    );
    (fired, monitored, trace.broadcasts.len())
}

#[test]
fn a_mechanism_registered_in_test_code_runs_in_process() {
    let reg = registry();
    let r = scenario("[mechanisms.relthreshold]\nrho = 0.1\neps = 0.05\n")
        .resolve_with(&reg)
        .expect("resolves against the extended registry");
    assert_eq!(r.mechanism.name(), "relthreshold");
    let (fired, monitored, samples) = counts(&r);
    for c in 0..4 {
        assert_eq!(monitored[c], 3 * r.steps, "monitored at every step");
        assert!(
            fired[c] > 3 && fired[c] < monitored[c],
            "channel {c}: {} fires",
            fired[c]
        );
    }
    assert!(samples > 0);

    // A larger ρ fires less often.
    let loose = scenario("[mechanisms.relthreshold]\nrho = 1.0\neps = 0.05\n")
        .resolve_with(&reg)
        .unwrap();
    let (fewer, _, _) = counts(&loose);
    assert!(
        fewer.iter().sum::<u64>() < fired.iter().sum::<u64>(),
        "{fewer:?} vs {fired:?}"
    );
    // The table may be omitted: the parameter struct's defaults are those of the first run.
    let defaults = scenario("").resolve_with(&reg).unwrap();
    assert_eq!(counts(&defaults).0, fired);
}

#[test]
fn its_table_is_checked_and_the_builtin_registry_does_not_know_it() {
    let reg = registry();
    let field = |table: &str| match scenario(table).resolve_with(&reg) {
        Err(ScenarioError::Mechanism { field, .. }) => field,
        other => panic!("{table:?}: {other:?}"),
    };
    assert_eq!(
        field("[mechanisms.relthreshold]\nrho = -1.0\n"),
        "mechanisms.relthreshold.rho"
    );
    assert_eq!(
        field("[mechanisms.relthreshold]\nrhoo = 1.0\n"),
        "mechanisms.relthreshold"
    );
    let e = scenario("").resolve().unwrap_err().to_string();
    assert!(e.contains("no mechanism 'relthreshold' is registered"), "{e}");
}

#[test]
fn its_weight_is_what_compare_would_tune() {
    let reg = registry();
    let entry = reg.get("relthreshold").unwrap();
    assert_eq!(
        reg.tunable().map(|e| e.name()).collect::<Vec<_>>(),
        ["detcm", "setcm", "relthreshold"]
    );
    let mut s = scenario("");
    assert_eq!(s.weight(entry).unwrap(), Some(0.1), "the default");
    s.set_weight(entry, 0.5).unwrap();
    assert_eq!(s.weight(entry).unwrap(), Some(0.5));
    assert_eq!(s.mechanisms["relthreshold"]["rho"].as_float(), Some(0.5));
    // What the launcher writes for the agent processes reads back exactly.
    let text = s.to_toml().unwrap();
    assert_eq!(Scenario::from_toml(&text, "written").unwrap(), s, "{text}");
    // What `swarm scenario print` shows for it, commented out.
    let printed = dstc_core::scenario::commented_toml_with(&reg);
    assert!(
        printed.contains("# [mechanisms.relthreshold]\n# rho = 0.1  # ρ ≥ 0"),
        "{printed}"
    );
    assert!(printed.contains("relthreshold (§9)"));
    assert_eq!(Scenario::from_toml(&printed, "printed").unwrap(), Scenario::default());
}

/// What a [`Listener`] saw at one evaluation: the step, the channel, and per neighbour
/// `(j, a_ij, x̂_j)` from its context.
#[derive(Clone, Debug)]
struct Seen {
    k: u64,
    channel: usize,
    neighbours: Vec<(u32, f64, f64)>,
}

/// Every evaluation of every [`Listener`] of the run in progress (only one test runs it).
static SEEN: Mutex<Vec<Seen>> = Mutex::new(Vec::new());

/// Fires on channel `c` at the steps `k` with `(k + c) % 5 == 0`, and writes down the
/// neighbour values its context carries.
#[derive(Clone, Debug)]
struct Listener {
    channel: usize,
}

impl TriggerMechanism for Listener {
    const NAME: &'static str = "listener";
    const META: Meta = Meta {
        display: "LISTEN",
        summary: "every 5 steps, staggered by channel; records the neighbours it sees",
        colour: [0, 0, 0],
        weight: None,
        consensus: true,
        params: &[],
    };
    type Params = NoParams;

    fn new(_: &NoParams, channel: usize, _dt: f64) -> Self {
        Self { channel }
    }

    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome {
        assert_eq!(cx.channel, self.channel);
        let nb = cx.neighbours.expect("the controller gives the held neighbour values");
        let neighbours = nb.ids().iter().zip(nb.iter()).map(|(&j, (w, h))| (j, w, h)).collect();
        SEEN.lock().unwrap().push(Seen {
            k: cx.k,
            channel: cx.channel,
            neighbours,
        });
        TriggerOutcome::monitored((cx.k + cx.channel as u64).is_multiple_of(5))
    }
}

/// The value of channel `c` that neighbour `j` last broadcast and that is due at step `k`
/// (sent at a step `≤ k − max(delay, 1)`: with no delay the values of step `k` arrive after
/// the sense phase), or 0 if none is.
fn last_broadcast(trace: &Trace, j: u32, c: usize, k: u64, delay: u64) -> f64 {
    trace
        .broadcasts
        .iter()
        .filter(|b| b.uav == j && b.mask & (1 << c) != 0 && b.step + delay.max(1) <= k)
        .max_by_key(|b| b.step)
        .map_or(0.0, |b| b.values[c])
}

#[test]
fn a_mechanism_sees_the_values_its_neighbours_last_broadcast() {
    let reg = Registry::builtin()
        .clone()
        .with(Entry::of::<Listener>())
        .expect("a new name");
    for (delay, drop) in [(1, 0.0), (0, 0.0), (3, 0.3)] {
        let text =
            format!("mechanism = \"listener\"\nt_end = 1.0\ncomm_delay_steps = {delay}\ncomm_drop_prob = {drop}\n");
        let r = Scenario::from_toml(&text, "listener.toml")
            .expect("the scenario parses")
            .resolve_with(&reg)
            .expect("resolves");
        SEEN.lock().unwrap().clear();
        let mut trace = Trace::new(&r);
        let res = run_in_process(&r, &[], &mut trace, |_| {}).expect("in-memory run");
        assert_eq!(res.outcome, Outcome::Completed);
        let seen = std::mem::take(&mut *SEEN.lock().unwrap());
        let agents = r.scenario.agents as u64;
        assert_eq!(
            seen.len() as u64,
            agents * 4 * (r.steps + 1),
            "every agent, channel and step"
        );
        let mut nonzero = 0;
        for s in &seen {
            // The neighbour list of the agent that evaluated, with its graph weights.
            let ids: Vec<u32> = s.neighbours.iter().map(|n| n.0).collect();
            let weights: Vec<f64> = s.neighbours.iter().map(|n| n.1).collect();
            assert!(
                r.graph
                    .neighbours
                    .iter()
                    .any(|g| g.iter().map(|n| n.0).eq(ids.iter().copied())
                        && g.iter().map(|n| n.1).eq(weights.iter().copied())),
                "{s:?} is no agent's neighbour list"
            );
            for &(j, _, held) in &s.neighbours {
                let want = last_broadcast(&trace, j, s.channel, s.k, delay);
                assert_eq!(held.to_bits(), want.to_bits(), "delay {delay}: {s:?}, neighbour {j}");
                nonzero += (held != 0.0) as usize;
            }
        }
        assert!(
            nonzero > seen.len(),
            "delay {delay}: mostly non-zero held values ({nonzero})"
        );
        if drop > 0.0 {
            assert!(res.broadcasts_dropped > 0, "some values were lost at the sender");
        }
    }
}

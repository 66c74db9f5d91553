//! A mechanism written here, registered at run time, flown across "processes": the
//! coordinator, the plant and each agent driver of `dstc-ipc` on a thread of its own with its
//! own iceoryx2 node (`swarm_tests::ThreadRun`), against the same scenario in-process. The
//! binaries cannot know the mechanism; the drivers take the registry (`run_with`).

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use dstc_core::scenario::{Resolved, Scenario};
use dstc_core::trigger::{Context, Entry, InvalidParam, Meta, Registry, TriggerMechanism, TriggerOutcome};
use dstc_protocol::run_in_process;
use dstc_rundir::output::Summary;
use dstc_rundir::report::{coordinator_report_path, plant_report_path, read_report, CoordinatorReport, PlantReport};
use dstc_rundir::{summarize, Recorder, RunFiles};
use serde::{Deserialize, Serialize};
use swarm_tests::*;

/// Broadcasts when the signal has moved from its last broadcast value by more than a fraction
/// `r` of that value plus a floor: `|x − x̂| > r·|x̂| + floor`.
#[derive(Clone, Debug)]
struct RelativeStep {
    p: RelativeStepParams,
}

/// `[mechanisms.relstep]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RelativeStepParams {
    /// Relative threshold, ≥ 0.
    r: f64,
    /// Absolute floor, > 0 (m/s on the velocity channel, deg/s on the others).
    floor: f64,
}

impl Default for RelativeStepParams {
    fn default() -> Self {
        Self { r: 0.2, floor: 0.05 }
    }
}

impl TriggerMechanism for RelativeStep {
    const NAME: &'static str = "relstep";
    const META: Meta = Meta {
        display: "RELSTEP",
        summary: "relative step |x − x̂| > r|x̂| + floor",
        colour: [20, 160, 120],
        weight: None,
        consensus: true,
        params: &[
            ("r", "r ≥ 0, relative threshold"),
            ("floor", "floor > 0, absolute floor"),
        ],
    };
    type Params = RelativeStepParams;

    fn check(p: &RelativeStepParams) -> Result<(), InvalidParam> {
        if !(p.r.is_finite() && p.r >= 0.0) {
            return Err(InvalidParam::new("r", format!("must be ≥ 0 (got {})", p.r)));
        }
        if !(p.floor.is_finite() && p.floor > 0.0) {
            return Err(InvalidParam::new("floor", format!("must be > 0 (got {})", p.floor)));
        }
        Ok(())
    }

    fn new(p: &RelativeStepParams, _channel: usize, _dt: f64) -> Self {
        Self { p: p.clone() }
    }

    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome {
        TriggerOutcome::monitored((cx.x - cx.held).abs() > self.p.r * cx.held.abs() + self.p.floor)
    }
}

fn registry() -> Registry {
    Registry::builtin()
        .clone()
        .with(Entry::of::<RelativeStep>())
        .expect("relstep is a new name")
}

/// The paper scenario, shortened: 3 UAVs for 3 s, flying `mechanism`, with relstep's table.
fn scenario(mechanism: &str) -> Scenario {
    let text =
        format!("mechanism = \"{mechanism}\"\nagents = 3\nt_end = 3.0\n[mechanisms.relstep]\nr = 0.2\nfloor = 0.05\n");
    Scenario::from_toml(&text, "relstep.toml").expect("the scenario parses")
}

/// The in-process run of `r` into `dir` (trajectory.csv, triggers.csv) and its summary.
fn in_process(r: &Resolved, dir: &Path) -> Summary {
    std::fs::create_dir_all(dir).expect("run directory");
    let mut rec = Recorder::create(&RunFiles::new(dir), r).expect("recorder");
    let res = run_in_process(r, &[], &mut rec, |_| {}).expect("in-process run");
    summarize(r, rec, &res, 0.0).expect("summary")
}

#[test]
fn a_mechanism_registered_in_test_code_runs_across_processes_bit_identically() {
    let reg = registry();
    let dir = Scratch::new("plugin-across");
    let s = scenario("relstep");
    let r = s.resolve_with(&reg).expect("resolves against the extended registry");
    assert_eq!(r.mechanism.name(), "relstep");
    let ip = in_process(&r, &dir.join("in"));

    let across = dir.join("across");
    let run_id = unique_run_id("plugin");
    let run = ThreadRun {
        scenario: &s,
        registry: Arc::new(reg.clone()),
        dir: &across,
        run_id: &run_id,
        deadline: Duration::from_secs(120),
    };
    run.run().unwrap_or_else(|e| panic!("the run in threads failed: {e}"));
    let plant: PlantReport = read_report(&plant_report_path(&across)).expect("plant.json");
    let coord: CoordinatorReport = read_report(&coordinator_report_path(&across)).expect("coordinator.json");

    // The same trajectory, bit for bit.
    assert_eq!(plant.trajectory.sha256, ip.trajectory_sha256, "trajectory hash");
    assert_eq!(plant.trajectory.rows, (r.steps + 1) * 3, "trajectory rows");
    let file = |d: &Path| std::fs::read(d.join("trajectory.csv")).expect("trajectory.csv");
    assert!(
        file(&across) == file(&dir.join("in")),
        "trajectory.csv differs between the modes"
    );
    // The same broadcasts: the agents flew relstep, not a built-in.
    let (_, across_rows) = trigger_rows(&across.join("triggers.csv"));
    let (_, in_rows) = trigger_rows(&dir.join("in/triggers.csv"));
    assert_eq!(multiset(&across_rows), multiset(&in_rows), "triggers.csv rows");
    let sent = ip.messages.broadcasts_sent;
    assert_eq!(
        coord.broadcasts_received(),
        sent,
        "broadcasts counted by the coordinator"
    );

    // And relstep is not DSTCM: the same scenario under DSTCM broadcasts another number.
    let dstcm = scenario("dstcm").resolve_with(&reg).expect("dstcm resolves");
    let dstcm_sent = in_process(&dstcm, &dir.join("dstcm")).messages.broadcasts_sent;
    assert!(sent > 0, "relstep never fired");
    assert_ne!(sent, dstcm_sent, "relstep broadcast as often as DSTCM");
}

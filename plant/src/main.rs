//! `swarm-plant`: integrates every UAV's 6-DOF model. Each step it waits for the controls of
//! every live agent, records the row, integrates (`dstc_core::sim::Plant`) and publishes the
//! states of the next step. A missing control is noticed through a bounded wait and confirmed
//! through iceoryx2's dead-node view; the orphaned UAV then flies under the failsafe. It
//! writes `trajectory.csv` and `plant.json`.

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use dstc_core::control::Telemetry;
use dstc_core::model::Controls;
use dstc_core::sim::{breakdown, Breakdown, Plant};
use dstc_node::{unix_s, NodeArgs};
use dstc_protocol::msg::{Command, ControlMsg, ControlsMsg, Expect, NewlyDead, StatesKind, StatesMsg};
use dstc_protocol::Suspicion;
use dstc_rundir::report::{plant_report_path, write_report, DetectedFault, PlantReport};
use dstc_rundir::{RunFiles, TrajectoryRecorder};
use dstc_transport::{dead_nodes, list_dead_nodes, Endpoint, Role, Topic, WaitOutcome, Wake};

/// The plant process of a swarm run (started by `swarm run`, or by hand — see docs/protocol.md).
#[derive(Debug, Parser)]
#[command(name = "swarm-plant", version)]
struct Args {
    /// How long after a step's release a missing control makes the plant look for dead nodes
    /// (ms), at least: slow steps and fruitless checks widen the wait (`dstc_protocol::Suspicion`).
    #[arg(long, default_value_t = 5)]
    suspect_ms: u64,
    /// Spool trajectory rows as raw bits and write trajectory.csv after the last step
    /// (`swarm run --trajectory-writes`); without it, each row is formatted during the loop.
    #[arg(long)]
    defer_trajectory: bool,
    #[command(flatten)]
    node: NodeArgs,
}

/// Longest interval between two dead-node checks while a control is missing.
const MAX_BACKOFF: Duration = Duration::from_millis(160);

fn main() {
    let args: Args = dstc_node::parse_cli();
    dstc_node::process_main("swarm-plant", &args.node, || run(&args))
}

/// Which of `missing` (1-based ids) iceoryx2 reports dead; errors if the coordinator is.
fn confirm_dead(run_id: &str, missing: &[u32]) -> Result<Vec<u32>> {
    let dead = list_dead_nodes(run_id)?;
    let prefix = format!("{run_id}/");
    let mut out = vec![];
    for name in &dead {
        let role = name.strip_prefix(&prefix).unwrap_or(name);
        if role == "coordinator" {
            bail!("the coordinator died");
        }
        if let Some(id) = role.strip_prefix("agent-").and_then(|x| x.parse::<u32>().ok()) {
            if missing.contains(&id) {
                out.push(id);
            }
        }
    }
    Ok(out)
}

fn run(a: &Args) -> Result<()> {
    let r = a.node.resolve().context("scenario")?;
    let s = &r.scenario;
    let n = s.agents;
    let ep = Endpoint::open(&a.node.transport(&r), Role::Plant)?;
    let mut control = ep.subscriber(Topic::Control)?;
    let mut inbound = ep.subscriber(Topic::Controls)?;
    let mut states_out = ep.publisher(Topic::States)?;
    let coordinator = ep.notifier(Wake::Coordinator)?;
    // Last port: the coordinator's start-up barrier counts it.
    let mut wake = ep.waiter(Wake::Plant)?;
    wake.set_policy(a.node.wait_policy());
    let run = dstc_protocol::msg::run_tag(&a.node.run_id);
    let ex = Expect { run, agents: n as u32 };
    let max_len = states_out.max_len();
    let mut plant = Plant::new(&r);
    let files = RunFiles::new(&a.node.dir);
    let mut rec = if a.defer_trajectory {
        // Rows are spooled as raw bits and formatted after the last step (`TrajectorySpool`).
        TrajectoryRecorder::spooled(&files, &r)?
    } else {
        TrajectoryRecorder::create(&files, &r)?
    };
    let mut rep = PlantReport::default();

    // Start-up: wait for the coordinator's start.
    let start = Instant::now();
    let mut started = false;
    while !started {
        control.drain(|bytes| match ControlMsg::decode(bytes, &ex) {
            Ok(m) => started |= matches!(m.command, Command::Start | Command::Stop { .. }),
            Err(_) => rep.rejected += 1,
        })?;
        if started {
            break;
        }
        match wake.wait(a.node.startup_timeout().saturating_sub(start.elapsed()))? {
            WaitOutcome::Notified => {}
            WaitOutcome::TimedOut => bail!("no start from the coordinator within {:?}", a.node.startup_timeout()),
            WaitOutcome::Interrupted => bail!("interrupted during start-up"),
        }
    }

    let mut controls = vec![Controls::default(); n];
    let mut tels = vec![Telemetry::default(); n];
    let mut alive = vec![true; n];
    let mut got = vec![false; n];
    // Agents whose control of the step said that nothing fired: no broadcast to read (the
    // quiet set of the next states; see dstc_protocol::msg::StatesMsg).
    let mut quiet = vec![false; n];
    // UAVs already integrated to the next step: each as soon as its control is in, so only
    // the last one's RK4 step is left when the step's controls are complete.
    let mut advanced = vec![false; n];
    let mut row = plant.states().to_vec();
    let mut interrupted = false;
    // At most a quarter of the step deadline, so that a check still comes well before it.
    let mut suspicion = Suspicion::new(Duration::from_millis(a.suspect_ms), a.node.step_timeout() / 4);
    states_out.send_with(max_len, |b| {
        StatesMsg::encode(run, 0, StatesKind::States, plant.states(), [0; 4], &[], b)
    })?;
    rep.states_sent += 1;
    coordinator.notify()?;
    for k in 0..=r.steps {
        let _step = tracing::debug_span!("step", k).entered();
        let last = k == r.steps;
        got.iter_mut().zip(&alive).for_each(|(g, a)| *g = !a);
        quiet.fill(false);
        advanced.fill(false);
        let mut have = alive.iter().filter(|a| !**a).count();
        let mut violation: Option<(u32, u8)> = None;
        let mut released: Option<Instant> = None;
        let mut deadline = Instant::now() + a.node.step_timeout();
        let mut dead_now: Vec<u32> = vec![];
        let mut joined: Vec<u32> = vec![];
        let mut next_check: Option<Instant> = None;
        let suspect = suspicion.window();
        let mut backoff = suspect;
        let mut checked = false;
        loop {
            // The control topic is drained every step (its buffer holds a few steps); the
            // release of step k starts the suspicion clock.
            control.drain(|bytes| match ControlMsg::decode(bytes, &ex) {
                Ok(ControlMsg {
                    command: Command::Stop { .. },
                    ..
                }) => interrupted = true,
                Ok(ControlMsg {
                    header,
                    command: Command::Step { .. },
                }) if header.step == k => {
                    if released.is_none() {
                        released = Some(Instant::now());
                        deadline = Instant::now() + a.node.step_timeout();
                    }
                }
                Ok(ControlMsg {
                    header,
                    command: Command::Joined { id },
                }) if header.step == k => joined.push(id),
                Ok(_) => {}
                Err(_) => rep.rejected += 1,
            })?;
            // A restarted agent takes its UAV back from this step: it needs the states of this
            // step, published before it existed, so they go out again (the coordinator waits
            // for them before the release).
            for id in joined.drain(..) {
                let i = id as usize - 1;
                if !alive[i] {
                    alive[i] = true;
                    got[i] = false;
                    have -= 1;
                    rep.rejoined.push((id, k));
                }
                states_out.send_with(max_len, |b| {
                    // The quiet set of step k − 1 is spent: the newcomer reads everything.
                    StatesMsg::encode(run, k, StatesKind::States, plant.states(), [0; 4], &[], b)
                })?;
                rep.states_sent += 1;
                coordinator.notify()?;
                tracing::warn!(agent = id, step = k, "agent rejoined: its UAV is controlled again");
            }
            inbound.drain(|bytes| match ControlsMsg::decode(bytes, &ex) {
                Ok(m) if m.header.step == k && !got[m.header.sender as usize - 1] => {
                    let i = m.header.sender as usize - 1;
                    got[i] = true;
                    have += 1;
                    controls[i] = m.controls;
                    tels[i] = m.telemetry;
                    quiet[i] = m.telemetry.fired_mask == 0 && m.violation.is_none();
                    // A bad control ends the run below; a good one can fly now.
                    if !last && m.violation.is_none() && m.controls.is_finite() {
                        plant.advance(k, i, &m.controls);
                        advanced[i] = true;
                    }
                    if let Some(c) = m.violation {
                        // The lowest id wins, as in the in-process run.
                        if violation.is_none_or(|(u, _)| m.header.sender < u) {
                            violation = Some((m.header.sender, c));
                        }
                    }
                }
                Ok(_) | Err(_) => rep.rejected += 1,
            })?;
            if have == n || interrupted {
                break;
            }
            let now = Instant::now();
            let due = match (released, next_check) {
                (Some(t), None) => t + suspect,
                (_, Some(c)) => c,
                (None, None) => deadline,
            };
            if released.is_some() && now >= due {
                // Back off: a check lists every node of the run (O(N) files), and a slow but
                // live agent (large N, loaded machine) must not turn the plant into a scanner.
                backoff = (backoff * 2).min(MAX_BACKOFF);
                next_check = Some(now + backoff);
                let missing: Vec<u32> = (0..n).filter(|&i| !got[i]).map(|i| i as u32 + 1).collect();
                let t_check = Instant::now();
                let confirmed = confirm_dead(&a.node.run_id, &missing)?;
                checked = true;
                if confirmed.is_empty() {
                    suspicion.false_alarm();
                }
                tracing::debug!(
                    step = k,
                    ?missing,
                    ?confirmed,
                    took_us = t_check.elapsed().as_micros() as u64,
                    "dead-node check"
                );
                for &id in &confirmed {
                    let i = id as usize - 1;
                    alive[i] = false;
                    got[i] = true;
                    have += 1;
                    dead_now.push(id);
                    rep.faults.push(DetectedFault {
                        agent: id,
                        detected_at_step: k,
                        detected_unix_s: unix_s(),
                    });
                    tracing::warn!(agent = id, step = k, "agent dead: its UAV flies under the failsafe");
                }
                if !confirmed.is_empty() {
                    // Now remove what the dead left (its subscribers would fill up and block
                    // every publisher within a few steps); slower, so after the detection.
                    dead_nodes(&a.node.run_id)?;
                }
                if have == n {
                    break;
                }
            }
            if now >= deadline {
                let missing: Vec<usize> = (0..n).filter(|&i| !got[i]).map(|i| i + 1).collect();
                bail!(
                    "step {k}: no controls from agent(s) {missing:?} within {:?}",
                    a.node.step_timeout()
                );
            }
            let slice = match (released, next_check) {
                (Some(t), None) => (t + suspect).saturating_duration_since(now).min(deadline - now),
                (_, Some(c)) => c.saturating_duration_since(now).min(deadline - now),
                (None, None) => deadline - now,
            };
            if wake.wait(slice)? == WaitOutcome::Interrupted {
                interrupted = true;
                break;
            }
        }
        if interrupted {
            tracing::warn!(step = k, "stopped before the end");
            break;
        }
        if let (Some(t), false) = (released, checked) {
            suspicion.step_completed(t.elapsed());
        }
        rep.controls_received += alive.iter().filter(|a| **a).count() as u64;
        let t = k as f64 * s.dt;
        if let Some((uav, c)) = violation {
            rep.divergence = Some(breakdown(uav, Breakdown::Constraint(c), k, s.dt));
            break;
        }
        let cmd = s.commands.at(t);
        for i in (0..n).filter(|&i| !alive[i]) {
            (controls[i], tels[i]) = plant.orphan(i, s.failsafe, &cmd, &controls[i]);
        }
        if let Some(i) = controls.iter().position(|u| !u.is_finite()) {
            rep.divergence = Some(breakdown(i as u32 + 1, Breakdown::Control, k, s.dt));
            break;
        }
        if last {
            rec.record(k, plant.states(), &tels, &controls, &alive, true)?;
            break;
        }
        // Up to four deaths per step travel in the states header; more wait a step.
        let mut newly_dead: NewlyDead = [0; 4];
        for (slot, id) in newly_dead.iter_mut().zip(dead_now.iter()) {
            *slot = *id;
        }
        if dead_now.len() > 4 {
            bail!(
                "{} agents died in one step; at most 4 can be announced per step",
                dead_now.len()
            );
        }
        row.copy_from_slice(plant.states());
        // The rest (UAVs under the failsafe), then every UAV moves to k + 1 at once.
        for i in (0..n).filter(|&i| !advanced[i]) {
            plant.advance(k, i, &controls[i]);
        }
        plant.commit();
        let bad = plant.states().iter().position(|x| !x.is_finite());
        if bad.is_none() {
            states_out.send_with(max_len, |b| {
                StatesMsg::encode(run, k + 1, StatesKind::States, plant.states(), newly_dead, &quiet, b)
            })?;
            rep.states_sent += 1;
            coordinator.notify()?;
        }
        // The row of step k is written while the agents already compute step k + 1.
        rec.record(k, &row, &tels, &controls, &alive, false)?;
        if let Some(i) = bad {
            rep.divergence = Some(breakdown(i as u32 + 1, Breakdown::State, k + 1, s.dt));
            break;
        }
    }
    // Tell the coordinator the step loop is over (it waits for this before it finishes); a
    // deferred trajectory is written after, off the clock of the loop (`timing.render_s`).
    states_out.send_with(max_len, |b| {
        StatesMsg::encode(run, r.steps, StatesKind::Done, &[], [0; 4], &[], b)
    })?;
    coordinator.notify()?;
    rep.trajectory = rec.finish()?;
    tracing::info!(
        rows = rep.trajectory.rows,
        took_s = rep.trajectory.render_s,
        "trajectory.csv written"
    );
    rep.alive = alive;
    rep.interrupted = interrupted;
    write_report(&plant_report_path(&a.node.dir), &rep)?;
    Ok(())
}

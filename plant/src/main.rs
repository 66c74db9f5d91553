//! `swarm-plant`: integrates every UAV's 6-DOF model. Each step it waits for the controls of
//! every agent, records the row, integrates (`common::sim::Plant`) and publishes the states of
//! the next step. It writes `trajectory.csv` and `plant.json`.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use common::control::Telemetry;
use common::model::Controls;
use common::msg::{Command, ControlMsg, ControlsMsg, Expect, StatesKind, StatesMsg};
use common::node::{plant_report_path, write_report, NodeArgs, PlantReport};
use common::output::Divergence;
use common::sim::{Plant, RunFiles, TrajectoryRecorder};
use common::transport::{Endpoint, Role, Topic, WaitOutcome, Wake};
use common::CHANNELS;

/// The plant process of a swarm run (started by `swarm run`, or by hand — see docs/protocol.md).
#[derive(Debug, Parser)]
#[command(name = "swarm-plant", version)]
struct Args {
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    let args = Args::parse();
    common::node::init_tracing();
    let _g = tracing::info_span!("plant").entered();
    if let Err(e) = run(&args) {
        tracing::error!("{e:#}");
        eprintln!("swarm-plant: {e:#}");
        std::process::exit(1);
    }
}

fn run(a: &Args) -> Result<()> {
    let r = a.node.resolve().context("scenario")?;
    let s = &r.scenario;
    let n = s.agents;
    let ep = Endpoint::open(&a.node.transport(n), Role::Plant)?;
    let mut control = ep.subscriber(Topic::Control)?;
    let mut inbound = ep.subscriber(Topic::Controls)?;
    let mut states_out = ep.publisher(Topic::States)?;
    let coordinator = ep.notifier(Wake::Coordinator)?;
    let mut wake = ep.waiter(Wake::Plant)?;
    let run = common::msg::run_tag(&a.node.run_id);
    let ex = Expect { run, agents: n as u32 };
    let max_len = states_out.max_len();
    let mut plant = Plant::new(&r);
    let mut rec = TrajectoryRecorder::create(&RunFiles::new(&a.node.dir), &r)?;
    let (mut controls_received, mut states_sent, mut rejected) = (0u64, 0u64, 0u64);

    // Start-up: the waiter is our last port; once the coordinator counts it, it starts the run.
    let start = Instant::now();
    let mut started = false;
    while !started {
        control.drain(|bytes| match ControlMsg::decode(bytes, &ex) {
            Ok(m) => started |= matches!(m.command, Command::Start | Command::Stop { .. }),
            Err(_) => rejected += 1,
        })?;
        if started {
            break;
        }
        let left = a.node.startup_timeout().saturating_sub(start.elapsed());
        match wake.wait(left)? {
            WaitOutcome::Notified => {}
            WaitOutcome::TimedOut => bail!("no start from the coordinator within {:?}", a.node.startup_timeout()),
            WaitOutcome::Interrupted => bail!("interrupted during start-up"),
        }
    }

    let mut controls = vec![Controls::default(); n];
    let mut tels = vec![Telemetry::default(); n];
    let mut got = vec![false; n];
    let mut divergence: Option<Divergence> = None;
    let mut interrupted = false;
    states_out.send_with(max_len, |b| {
        StatesMsg::encode(run, 0, StatesKind::States, plant.states(), b)
    })?;
    states_sent += 1;
    coordinator.notify()?;
    for k in 0..=r.steps {
        let _step = tracing::debug_span!("step", k).entered();
        let last = k == r.steps;
        got.iter_mut().for_each(|g| *g = false);
        let mut have = 0;
        let mut violation: Option<(u32, u8)> = None;
        // The control topic must be drained every step (its buffer holds a few steps).
        control.drain(|bytes| {
            if let Ok(ControlMsg {
                command: Command::Stop { .. },
                ..
            }) = ControlMsg::decode(bytes, &ex)
            {
                interrupted = true;
            }
        })?;
        let deadline = Instant::now() + a.node.step_timeout();
        while have < n {
            inbound.drain(|bytes| match ControlsMsg::decode(bytes, &ex) {
                Ok(m) if m.header.step == k && !got[m.header.sender as usize - 1] => {
                    let i = m.header.sender as usize - 1;
                    got[i] = true;
                    have += 1;
                    controls[i] = m.controls;
                    tels[i] = m.telemetry;
                    if let Some(c) = m.violation {
                        // The lowest id wins, as in the in-process run.
                        if violation.is_none_or(|(u, _)| m.header.sender < u) {
                            violation = Some((m.header.sender, c));
                        }
                    }
                }
                Ok(_) | Err(_) => rejected += 1,
            })?;
            if have == n {
                break;
            }
            control.drain(|bytes| {
                if let Ok(ControlMsg {
                    command: Command::Stop { .. },
                    ..
                }) = ControlMsg::decode(bytes, &ex)
                {
                    interrupted = true;
                }
            })?;
            if interrupted {
                break;
            }
            match wake.wait(deadline.saturating_duration_since(Instant::now()))? {
                WaitOutcome::Notified => {}
                WaitOutcome::TimedOut => {
                    let missing: Vec<usize> = (0..n).filter(|&i| !got[i]).map(|i| i + 1).collect();
                    bail!(
                        "step {k}: no controls from agent(s) {missing:?} within {:?}",
                        a.node.step_timeout()
                    );
                }
                WaitOutcome::Interrupted => {
                    interrupted = true;
                    break;
                }
            }
        }
        if interrupted {
            tracing::warn!(step = k, "stopped before the end");
            break;
        }
        controls_received += n as u64;
        let t = k as f64 * s.dt;
        if let Some((uav, c)) = violation {
            divergence = Some(Divergence {
                uav,
                channel: CHANNELS[c as usize].into(),
                step: k,
                t,
                reason: "constraint violated: Π left (0, 1)".into(),
            });
            break;
        }
        if let Some(i) = controls.iter().position(|u| !u.is_finite()) {
            divergence = Some(Divergence {
                uav: i as u32 + 1,
                channel: "control".into(),
                step: k,
                t,
                reason: "non-finite control".into(),
            });
            break;
        }
        rec.record(k, plant.states(), &tels, &controls, last)?;
        if last {
            break;
        }
        plant.step(k, &controls);
        if let Some(i) = plant.states().iter().position(|x| !x.is_finite()) {
            divergence = Some(Divergence {
                uav: i as u32 + 1,
                channel: "state".into(),
                step: k + 1,
                t: (k + 1) as f64 * s.dt,
                reason: "non-finite state".into(),
            });
            break;
        }
        states_out.send_with(max_len, |b| {
            StatesMsg::encode(run, k + 1, StatesKind::States, plant.states(), b)
        })?;
        states_sent += 1;
        coordinator.notify()?;
    }
    let trajectory = rec.finish()?;
    write_report(
        &plant_report_path(&a.node.dir),
        &PlantReport {
            trajectory,
            controls_received,
            states_sent,
            rejected,
            divergence,
        },
    )?;
    // Tell the coordinator the record is complete (it waits for this before it finishes).
    states_out.send_with(max_len, |b| StatesMsg::encode(run, r.steps, StatesKind::Done, &[], b))?;
    coordinator.notify()?;
    Ok(())
}

//! `swarm-agent`: one UAV's controller as its own process. Each step it reads its own state,
//! lets its mechanism decide whether to broadcast (and publishes only then), and sends its
//! controls to the plant. All control logic is `common::control`; this file moves bytes.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use common::msg::{AgentMsg, Command, ControlMsg, ControlsMsg, Expect, Header, StatesMsg};
use common::node::{agent_report_path, write_report, AgentReport, NodeArgs};
use common::sim::AgentSlot;
use common::transport::{Endpoint, Role, Subscriber, Topic, WaitOutcome, Wake};

/// One UAV agent of a swarm run (started by `swarm run`, or by hand — see docs/protocol.md).
#[derive(Debug, Parser)]
#[command(name = "swarm-agent", version)]
struct Args {
    /// This agent's UAV id (1-based).
    #[arg(long)]
    id: u32,
    /// Restarted agent: take the UAV back at this step boundary (no start-up handshake; the
    /// transforms start there, with that time as their origin).
    #[arg(long, value_name = "STEP")]
    rejoin_at: Option<u64>,
    /// With --rejoin-at: the agents that have left the swarm at that boundary (not neighbours).
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    dead: Vec<u32>,
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    let args = Args::parse();
    let name = format!("swarm-agent {}", args.id);
    common::node::process_main(&name, &args.node, || run(&args))
}

fn run(a: &Args) -> Result<()> {
    let r = a.node.resolve().context("scenario")?;
    let s = &r.scenario;
    let n = s.agents;
    if a.id < 1 || a.id as usize > n {
        bail!("--id {} is not a UAV of this run (1..={n})", a.id);
    }
    if s.comm_delay_steps == 0 {
        bail!("comm_delay_steps = 0 needs the in-process run (a broadcast cannot be used in the step that sends it)");
    }
    let ep = Endpoint::open(&a.node.transport(n), Role::Agent(a.id))?;
    let mut control = ep.subscriber(Topic::Control)?;
    let mut states = ep.subscriber(Topic::States)?;
    // Only the neighbours' broadcast services: a drain costs O(degree).
    let neighbour_ids: Vec<u32> = r.graph.neighbours[a.id as usize - 1].iter().map(|n| n.0).collect();
    let mut inbound = neighbour_ids
        .iter()
        .map(|&j| ep.subscriber(Topic::BroadcastFrom(j)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut outbound = ep.publisher(Topic::BroadcastFrom(a.id))?;
    let mut controls = ep.publisher(Topic::Controls)?;
    let plant = ep.notifier(Wake::Plant)?;
    let mut wake = ep.waiter(Wake::Agents)?;
    wake.set_policy(a.node.wait_policy());
    let run = common::msg::run_tag(&a.node.run_id);
    let ex = Expect { run, agents: n as u32 };
    let mut slot = AgentSlot::new(&r, a.id);
    let graph = &r.graph.neighbours[a.id as usize - 1];
    for &d in &a.dead {
        slot.neighbours.remove(d);
    }
    let mut rep = AgentReport {
        id: a.id,
        ..AgentReport::default()
    };
    let max_len = outbound.max_len();

    // Start-up: the waiter is our last port; once the coordinator counts it, it starts the run.
    let start = Instant::now();
    // A restarted agent joins a running swarm: no start, its first step is the rejoin step.
    let mut started = a.rejoin_at.is_some();
    let mut early_release = None;
    while !started {
        control.drain(|bytes| match ControlMsg::decode(bytes, &ex) {
            Ok(ControlMsg {
                command: Command::Start | Command::Stop { .. },
                ..
            }) => started = true,
            // The release of step 0 may come in the same drain as the start: keep it.
            Ok(ControlMsg {
                header,
                command: Command::Step { last },
            }) if header.step == 0 => {
                started = true;
                early_release = Some(last);
            }
            Ok(_) | Err(_) => rep.rejected += 1,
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

    let mut k: u64 = a.rejoin_at.unwrap_or(0);
    loop {
        // Wait for the release of step k (or a stop).
        let mut released: Option<bool> = early_release.take();
        let mut stop = false;
        let deadline = Instant::now() + a.node.step_timeout();
        loop {
            control.drain(|bytes| match ControlMsg::decode(bytes, &ex) {
                Ok(ControlMsg {
                    header,
                    command: Command::Step { last },
                }) if header.step == k => released = Some(last),
                Ok(ControlMsg {
                    command: Command::Stop { .. },
                    ..
                }) => stop = true,
                Ok(ControlMsg {
                    command: Command::Start,
                    ..
                }) => {}
                // A neighbour died: it leaves the consensus terms from this step on.
                Ok(ControlMsg {
                    header,
                    command: Command::Members { dead },
                }) if header.step == k => slot.neighbours.remove(dead),
                // A restarted neighbour is back (held values 0 until it broadcasts).
                Ok(ControlMsg {
                    header,
                    command: Command::Joined { id },
                }) if header.step == k => {
                    if id != a.id {
                        slot.neighbours.restore(id, graph)
                    }
                }
                Ok(_) | Err(_) => rep.rejected += 1,
            })?;
            if released.is_some() || stop {
                break;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match wake.wait(left)? {
                WaitOutcome::Notified => {}
                WaitOutcome::TimedOut => bail!(
                    "step {k} was not released within {:?} (coordinator gone?)",
                    a.node.step_timeout()
                ),
                WaitOutcome::Interrupted => bail!("interrupted at step {k}"),
            }
        }
        if stop {
            tracing::info!(step = k, "stopped by the coordinator");
            break;
        }
        let last = released == Some(true);
        let _step = tracing::debug_span!("step", k).entered();
        // Own state of step k (published by the plant before the coordinator released k).
        // The plant may still be inside the send that already reached the coordinator (one
        // sample goes to every subscriber in turn), so the state can trail the release by a
        // few µs: poll briefly, sleeping, within the step deadline.
        let mut own = None;
        let wait_state = Instant::now() + a.node.step_timeout();
        loop {
            states.drain(|bytes| match StatesMsg::state_of(bytes, &ex, a.id) {
                Ok((h, st)) if h.step == k => own = Some(st),
                Ok(_) => rep.rejected += 1,
                Err(_) => {
                    // A Done sample carries no states; anything else is junk.
                    if StatesMsg::head(bytes, &ex).is_err() {
                        rep.rejected += 1;
                    }
                }
            })?;
            if own.is_some() || Instant::now() >= wait_state {
                break;
            }
            // Yield first (the plant is the one to run), then back off to sleeping.
            if wait_state - Instant::now() > a.node.step_timeout() - std::time::Duration::from_micros(200) {
                std::thread::yield_now();
            } else {
                std::thread::sleep(std::time::Duration::from_micros(50));
            }
        }
        let Some(state) = own else {
            bail!(
                "no state for step {k} from the plant within {:?}",
                a.node.step_timeout()
            )
        };
        // Neighbours' broadcasts: held back until due (§9.1).
        take_broadcasts(&mut inbound, &neighbour_ids, &ex, a.id, k, &mut slot, &mut rep)?;
        slot.inbox.release(k, &mut slot.neighbours);
        let t = k as f64 * s.dt;
        let cmd = s.commands.at(t);
        let msg = match slot.controller.sense(k, t, &state, &cmd) {
            Ok(mut b) => {
                if !last {
                    for c in 0..4 {
                        rep.broadcasts[c] += ((b.mask >> c) & 1) as u64;
                    }
                    rep.dropped += slot.drop.apply(&mut b);
                    if !b.is_empty() {
                        outbound.send_with(max_len, |buf| AgentMsg::broadcast(run, &b).encode(buf))?;
                        rep.broadcast_samples += 1;
                    }
                }
                let (u, tel) = slot.controller.act(&slot.neighbours);
                ControlsMsg {
                    header: Header {
                        run,
                        step: k,
                        sender: a.id,
                    },
                    controls: u,
                    telemetry: tel,
                    violation: None,
                }
            }
            Err(v) => ControlsMsg {
                header: Header {
                    run,
                    step: k,
                    sender: a.id,
                },
                controls: Default::default(),
                telemetry: Default::default(),
                violation: Some(v.channel),
            },
        };
        controls.send_with(controls.max_len(), |buf| msg.encode(buf))?;
        rep.controls_sent += 1;
        plant.notify()?;
        if last || msg.violation.is_some() {
            break;
        }
        k += 1;
    }
    write_report(&agent_report_path(&a.node.dir, a.id), &rep)?;
    Ok(())
}

/// Drains the broadcast topic at step `k`: neighbours' broadcasts of steps ≤ k go to the inbox
/// (released when due), our own echoes are skipped, anything else is rejected.
fn take_broadcasts(
    inbound: &mut [Subscriber],
    from: &[u32],
    ex: &Expect,
    me: u32,
    k: u64,
    slot: &mut AgentSlot,
    rep: &mut AgentReport,
) -> Result<()> {
    for (sub, &j) in inbound.iter_mut().zip(from) {
        sub.drain(|bytes| match AgentMsg::decode(bytes, ex) {
            Ok(m) => {
                let b = m.as_broadcast();
                // A sample on neighbour j's service must come from j, and not from the future.
                if b.uav != j || b.uav == me || b.step > k {
                    rep.rejected += 1;
                } else if slot.neighbours.ids().contains(&b.uav) {
                    slot.inbox.push(b);
                }
            }
            Err(_) => rep.rejected += 1,
        })?;
    }
    Ok(())
}

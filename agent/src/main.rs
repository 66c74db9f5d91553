//! `swarm-agent`: one UAV's controller as its own process. Each step it reads its own state,
//! lets its mechanism decide whether to broadcast (and publishes only then), and sends its
//! controls to the plant. All control logic is `dstc_core::control`; this file moves bytes.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use dstc_core::model::UavState;
use dstc_core::sim::AgentSlot;
use dstc_node::NodeArgs;
use dstc_protocol::msg::{is_quiet, AgentMsg, Command, ControlMsg, ControlsMsg, Expect, Header, StatesKind, StatesMsg};
use dstc_rundir::report::{agent_report_path, write_report, AgentReport};
use dstc_transport::{Endpoint, Publisher, Role, Subscriber, Topic, WaitOutcome, Wake};

/// One UAV agent of a swarm run (started by `swarm run`, or by hand — see docs/protocol.md).
#[derive(Debug, Parser)]
#[command(name = "swarm-agent", version)]
struct Args {
    /// This agent's UAV id (1-based).
    #[arg(long)]
    id: u32,
    /// Host this many agents in this process: UAVs id, id+1, …, each with its own node and
    /// ports (`swarm run --agents-per-process`).
    #[arg(long, default_value_t = 1)]
    count: usize,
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
    let args: Args = dstc_node::parse_cli();
    let name = format!("swarm-agent {}", args.id);
    dstc_node::process_main(&name, &args.node, || run(&args))
}

/// One hosted agent: its controller, its own node and ports (its iceoryx2 identity), its
/// report.
struct Hosted {
    id: u32,
    slot: AgentSlot,
    /// The full neighbour list `(j, a_ij)` of the graph (for `Joined`).
    graph: Vec<(u32, f64)>,
    neighbour_ids: Vec<u32>,
    inbound: Vec<Subscriber>,
    outbound: Publisher,
    rep: AgentReport,
    /// Keeps the node (and so every port above) alive.
    _ep: Endpoint,
}

fn run(a: &Args) -> Result<()> {
    let r = a.node.resolve().context("scenario")?;
    let s = &r.scenario;
    let n = s.agents;
    let count = a.count.max(1) as u32;
    let last_id = a.id.saturating_add(count - 1);
    if a.id < 1 || last_id as usize > n {
        bail!("--id {} --count {count} names UAVs outside this run (1..={n})", a.id);
    }
    if s.comm_delay_steps == 0 {
        bail!("comm_delay_steps = 0 needs the in-process run (a broadcast cannot be used in the step that sends it)");
    }
    let cfg = a.node.transport(&r);
    let start_ports = Instant::now();
    // The process's shared ports live on the first hosted agent's node.
    let ep = Endpoint::open(&cfg, Role::Agent(a.id))?;
    let mut control = ep.subscriber(Topic::Control)?;
    let mut states = ep.subscriber(Topic::States)?;
    // One controls publisher for the process (sized for `count` samples per step).
    let mut controls = ep.publisher(Topic::Controls)?;
    let mut hosted = Vec::with_capacity(count as usize);
    let mut first_ep = Some(ep);
    for id in a.id..=last_id {
        let ep = match first_ep.take() {
            Some(ep) => ep,
            None => Endpoint::open(&cfg, Role::Agent(id))?,
        };
        let graph = r.graph.neighbours[id as usize - 1].clone();
        // Only the neighbours' broadcast services: a drain costs O(degree).
        let neighbour_ids: Vec<u32> = graph.iter().map(|n| n.0).collect();
        let inbound = neighbour_ids
            .iter()
            .map(|&j| ep.subscriber(Topic::BroadcastFrom(j)))
            .collect::<Result<Vec<_>, _>>()?;
        let outbound = ep.publisher(Topic::BroadcastFrom(id))?;
        let mut slot = AgentSlot::new(&r, id);
        for &d in &a.dead {
            slot.neighbours.remove(d);
        }
        hosted.push(Hosted {
            id,
            slot,
            graph,
            neighbour_ids,
            inbound,
            outbound,
            rep: AgentReport {
                id,
                ..AgentReport::default()
            },
            _ep: ep,
        });
    }
    let plant = hosted[0]._ep.notifier(Wake::Plant)?;
    // Last port: the coordinator's start-up barrier counts one waiter per agent process.
    let mut wake = hosted[0]._ep.waiter(Wake::Agents)?;
    wake.set_policy(a.node.wait_policy());
    tracing::info!(
        agents = hosted.len(),
        took_ms = start_ports.elapsed().as_millis() as u64,
        "nodes and ports open"
    );
    let run = dstc_protocol::msg::run_tag(&a.node.run_id);
    let ex = Expect { run, agents: n as u32 };
    // Samples of the shared subscriptions that failed their checks (reported by the first).
    let mut rejected = 0u64;

    // Start-up: the waiter is our last port; once the coordinator counts it, it starts the run.
    // A restarted agent joins a running swarm: no start, its first step is the rejoin step.
    let start = Instant::now();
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
            Ok(_) | Err(_) => rejected += 1,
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

    let mut own: Vec<Option<UavState>> = vec![None; hosted.len()];
    // The quiet set of this step's states (see `StatesMsg`): whose services need no read.
    let mut quiet: Vec<u8> = Vec::new();
    let mut k: u64 = a.rejoin_at.unwrap_or(0);
    // From the second step on, a release always comes with a notification not consumed yet
    // (the coordinator publishes, then notifies; it releases k + 1 only after our controls of
    // k), so the step starts with the wait, not with an empty read of the control service.
    let mut read_first = true;
    loop {
        // Wait for the release of step k (or a stop).
        let mut released: Option<bool> = early_release.take();
        let mut stop = false;
        let deadline = Instant::now() + a.node.step_timeout();
        loop {
            if released.is_none() && !std::mem::take(&mut read_first) {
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
            // Membership changes of step k come before its release: stop at the release.
            control.drain_until(|bytes| match ControlMsg::decode(bytes, &ex) {
                Ok(ControlMsg {
                    header,
                    command: Command::Step { last },
                }) if header.step == k => {
                    released = Some(last);
                    true
                }
                Ok(ControlMsg {
                    command: Command::Stop { .. },
                    ..
                }) => {
                    stop = true;
                    true
                }
                Ok(ControlMsg {
                    command: Command::Start,
                    ..
                }) => false,
                // A neighbour died: it leaves the consensus terms from this step on.
                Ok(ControlMsg {
                    header,
                    command: Command::Members { dead },
                }) if header.step == k => {
                    hosted.iter_mut().for_each(|h| h.slot.neighbours.remove(dead));
                    false
                }
                // A restarted neighbour is back (held values 0 until it broadcasts).
                Ok(ControlMsg {
                    header,
                    command: Command::Joined { id },
                }) if header.step == k => {
                    for h in hosted.iter_mut().filter(|h| h.id != id) {
                        h.slot.neighbours.restore(id, &h.graph);
                    }
                    false
                }
                Ok(_) | Err(_) => {
                    rejected += 1;
                    false
                }
            })?;
            if released.is_some() || stop {
                break;
            }
        }
        if stop {
            tracing::info!(step = k, "stopped by the coordinator");
            break;
        }
        let last = released == Some(true);
        let _step = tracing::debug_span!("step", k).entered();
        // Own states of step k (published by the plant before the coordinator released k).
        // The plant may still be inside the send that already reached the coordinator (one
        // sample goes to every subscriber in turn), so the state can trail the release by a
        // few µs: poll briefly, sleeping, within the step deadline.
        own.iter_mut().for_each(|o| *o = None);
        let wait_state = Instant::now() + a.node.step_timeout();
        loop {
            // One sample holds every hosted agent's state: stop at the first of step k.
            states.drain_until(|bytes| match StatesMsg::head(bytes, &ex) {
                Ok((h, StatesKind::States, _)) if h.step == k => {
                    for (o, hd) in own.iter_mut().zip(&hosted) {
                        match StatesMsg::state_of(bytes, &ex, hd.id) {
                            Ok((_, st)) => *o = Some(st),
                            Err(_) => rejected += 1,
                        }
                    }
                    // Checked by `head` already; an empty set (read everything) if not.
                    quiet.clear();
                    quiet.extend_from_slice(StatesMsg::quiet(bytes, &ex).unwrap_or_default());
                    true
                }
                // The plant re-publishes a step's states when an agent rejoins: the copy of an
                // earlier step is stale, not wrong. A Done sample carries no states.
                Ok((h, StatesKind::States, _)) if h.step < k => false,
                Ok((_, StatesKind::Done, _)) => false,
                Ok(_) | Err(_) => {
                    rejected += 1;
                    false
                }
            })?;
            if own.iter().all(Option::is_some) || Instant::now() >= wait_state {
                break;
            }
            // Yield first (the plant is the one to run), then back off to sleeping.
            if wait_state - Instant::now() > a.node.step_timeout() - std::time::Duration::from_micros(200) {
                std::thread::yield_now();
            } else {
                std::thread::sleep(std::time::Duration::from_micros(50));
            }
        }
        if own.iter().any(Option::is_none) {
            bail!(
                "no state for step {k} from the plant within {:?}",
                a.node.step_timeout()
            )
        }
        let t = k as f64 * s.dt;
        let cmd = s.commands.at(t);
        let mut violated = false;
        for (h, state) in hosted.iter_mut().zip(&own) {
            let Some(state) = state else { continue };
            violated |= agent_step(h, &mut controls, &ex, &quiet, run, k, t, &cmd, state, last)?;
        }
        plant.notify()?;
        if last || violated {
            break;
        }
        k += 1;
    }
    hosted[0].rep.rejected += rejected;
    for h in &hosted {
        write_report(&agent_report_path(&a.node.dir, h.id), &h.rep)?;
    }
    Ok(())
}

/// One hosted agent's step `k`: neighbours' broadcasts, sense, broadcast on trigger, act,
/// controls to the plant. Returns true on a constraint violation (reported to the plant).
#[allow(clippy::too_many_arguments)]
fn agent_step(
    h: &mut Hosted,
    controls: &mut Publisher,
    ex: &Expect,
    quiet: &[u8],
    run: u64,
    k: u64,
    t: f64,
    cmd: &dstc_core::control::Commands,
    state: &UavState,
    last: bool,
) -> Result<bool> {
    // Neighbours' broadcasts: held back until due (§9.1).
    take_broadcasts(
        &mut h.inbound,
        &h.neighbour_ids,
        quiet,
        ex,
        h.id,
        k,
        &mut h.slot,
        &mut h.rep,
    )?;
    h.slot.inbox.release(k, &mut h.slot.neighbours);
    let header = Header {
        run,
        step: k,
        sender: h.id,
    };
    let msg = match h.slot.controller.sense(k, t, state, cmd) {
        Ok(mut b) => {
            if !last {
                for c in 0..4 {
                    h.rep.broadcasts[c] += ((b.mask >> c) & 1) as u64;
                }
                h.rep.dropped += h.slot.drop.apply(&mut b);
                if !b.is_empty() {
                    let max_len = h.outbound.max_len();
                    h.outbound
                        .send_with(max_len, |buf| AgentMsg::broadcast(run, &b).encode(buf))?;
                    h.rep.broadcast_samples += 1;
                }
            }
            let (u, tel) = h.slot.controller.act(&h.slot.neighbours);
            ControlsMsg {
                header,
                controls: u,
                telemetry: tel,
                violation: None,
            }
        }
        Err(v) => ControlsMsg {
            header,
            controls: Default::default(),
            telemetry: Default::default(),
            violation: Some(v.channel),
        },
    };
    let max_len = controls.max_len();
    controls.send_with(max_len, |buf| msg.encode(buf))?;
    h.rep.controls_sent += 1;
    Ok(msg.violation.is_some())
}

/// Drains the broadcast services of the neighbours not in the `quiet` set of step `k − 1`:
/// their broadcasts of steps ≤ k go to the inbox (released when due), anything else is
/// rejected. A quiet neighbour's service is empty of everything due, so it is not read: a
/// sample it sends at step k is read at k + 1, when it is due (one-step delay, §9.1).
#[allow(clippy::too_many_arguments)]
fn take_broadcasts(
    inbound: &mut [Subscriber],
    from: &[u32],
    quiet: &[u8],
    ex: &Expect,
    me: u32,
    k: u64,
    slot: &mut AgentSlot,
    rep: &mut AgentReport,
) -> Result<()> {
    for (sub, &j) in inbound.iter_mut().zip(from).filter(|(_, &j)| !is_quiet(quiet, j)) {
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

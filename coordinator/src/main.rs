//! `swarm-coordinator`: steps lockstep time. It releases each step, waits for the plant's
//! states of the next one, and counts every broadcast it really receives (writing
//! `triggers.csv` from them). Optional real-time pacing.

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use dstc_core::control::Broadcast;
use dstc_node::{unix_s, NodeArgs};
use dstc_protocol::msg::{is_quiet, AgentMsg, Command, ControlMsg, Expect, Header, StatesKind, StatesMsg, COORDINATOR};
use dstc_rundir::output::TriggerLog;
use dstc_rundir::report::{coordinator_report_path, write_report, CoordinatorReport};
use dstc_rundir::RunFiles;
use dstc_transport::{Endpoint, Publisher, Role, Topic, WaitOutcome, Wake};

/// The coordinator of a swarm run (started by `swarm run`, or by hand — see docs/protocol.md).
#[derive(Debug, Parser)]
#[command(name = "swarm-coordinator", version)]
struct Args {
    /// Pace the run at this multiple of real time (0: as fast as possible).
    #[arg(long, default_value_t = 0.0)]
    realtime: f64,
    /// Pause at these step boundaries (comma-separated): print `PAUSE k` on stdout and wait
    /// for `GO` on stdin. The launcher kills agents there.
    #[arg(long, value_delimiter = ',')]
    pause_at: Vec<u64>,
    /// Restarted agents rejoin at these step boundaries (comma-separated `STEP:ID`): after the
    /// pause there, wait for the new process's ports, announce `Joined`, and wait for the
    /// plant's re-published states before the release.
    #[arg(long, value_delimiter = ',', value_parser = parse_rejoin)]
    rejoin_at: Vec<(u64, u32)>,
    #[command(flatten)]
    node: NodeArgs,
}

fn main() {
    let args: Args = dstc_node::parse_cli();
    dstc_node::process_main("swarm-coordinator", &args.node, || run(&args))
}

fn parse_rejoin(s: &str) -> Result<(u64, u32), String> {
    let (k, id) = s.split_once(':').ok_or_else(|| format!("{s}: expected STEP:ID"))?;
    Ok((
        k.parse().map_err(|e| format!("{s}: step: {e}"))?,
        id.parse().map_err(|e| format!("{s}: id: {e}"))?,
    ))
}

fn send(p: &mut Publisher, run: u64, step: u64, command: Command) -> Result<()> {
    let m = ControlMsg {
        header: Header {
            run,
            step,
            sender: COORDINATOR,
        },
        command,
    };
    p.send_with(p.max_len(), |b| m.encode(b))?;
    Ok(())
}

fn run(a: &Args) -> Result<()> {
    if !(a.realtime.is_finite() && a.realtime >= 0.0) {
        bail!("--realtime must be ≥ 0 (got {})", a.realtime);
    }
    let r = a.node.resolve().context("scenario")?;
    let s = &r.scenario;
    let n = s.agents;
    let ep = Endpoint::open(&a.node.transport(&r), Role::Coordinator)?;
    let mut control = ep.publisher(Topic::Control)?;
    let mut states = ep.subscriber(Topic::States)?;
    let mut broadcasts = (1..=n as u32)
        .map(|id| ep.subscriber(Topic::BroadcastFrom(id)))
        .collect::<Result<Vec<_>, _>>()?;
    let agents = ep.notifier(Wake::Agents)?;
    let plant = ep.notifier(Wake::Plant)?;
    let mut wake = ep.waiter(Wake::Coordinator)?;
    wake.set_policy(a.node.wait_policy());
    let run = dstc_protocol::msg::run_tag(&a.node.run_id);
    let ex = Expect { run, agents: n as u32 };
    let mut log = TriggerLog::create(&RunFiles::new(&a.node.dir).triggers(), n, s.dt)?;
    let mut rep = CoordinatorReport {
        received: vec![[0; 4]; n],
        ..CoordinatorReport::default()
    };

    // Start-up barrier: every process opens its waiter last, so N listeners on the agents'
    // wake-up and one on the plant's mean that every port of the run exists.
    // With --agents-per-process K, one waiter per agent process.
    let start = Instant::now();
    let procs = a.node.agent_processes(n);
    loop {
        let (na, np) = (agents.counts().receivers, plant.counts().receivers);
        if na >= procs && np >= 1 {
            break;
        }
        if start.elapsed() > a.node.startup_timeout() {
            bail!(
                "start-up: after {:?} only {na} of {procs} agent processes and {np} of 1 plant are up",
                a.node.startup_timeout()
            );
        }
        if wake.wait(Duration::from_millis(5))? == WaitOutcome::Interrupted {
            bail!("interrupted during start-up");
        }
    }
    send(&mut control, run, 0, Command::Start)?;
    plant.notify()?;
    agents.notify()?;
    tracing::info!(agents = n, steps = r.steps, "all processes up; started");

    let result = step_loop(
        a,
        &r,
        &ex,
        &mut control,
        &mut states,
        &mut broadcasts,
        &agents,
        &plant,
        &mut wake,
        &mut log,
        &mut rep,
    );
    rep.end_unix_s = unix_s();
    // Whatever happened, tell everybody to stop (samples outlive us, so late readers see it).
    let _ = send(
        &mut control,
        run,
        rep.steps_done,
        Command::Stop {
            reason: result.is_err() as u8,
        },
    );
    let _ = agents.notify();
    let _ = plant.notify();
    log.finish()?;
    write_report(&coordinator_report_path(&a.node.dir), &rep)?;
    result
}

#[allow(clippy::too_many_arguments)]
fn step_loop(
    a: &Args,
    r: &dstc_core::scenario::Resolved,
    ex: &Expect,
    control: &mut Publisher,
    states: &mut dstc_transport::Subscriber,
    broadcasts: &mut [dstc_transport::Subscriber],
    agents: &dstc_transport::Notifier,
    plant: &dstc_transport::Notifier,
    wake: &mut dstc_transport::Waiter,
    log: &mut TriggerLog,
    rep: &mut CoordinatorReport,
) -> Result<()> {
    let dt = r.scenario.dt;
    // The plant's states of step 0 come first.
    let mut done = false;
    let mut dead = Vec::new();
    // Agents announced dead and not rejoined: the membership a restarted agent starts from.
    let mut gone: Vec<u32> = Vec::new();
    let n = r.scenario.agents;
    let mut counter = BroadcastCounter::default();
    wait_states(a, ex, states, wake, 0, &mut done, &mut dead, &mut counter.quiet, rep)?;
    rep.step0_unix_s = unix_s();
    let t0 = Instant::now();
    for k in 0..=r.steps {
        let _step = tracing::debug_span!("step", k).entered();
        if a.realtime > 0.0 {
            let due = t0 + Duration::from_secs_f64(k as f64 * dt / a.realtime);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        // Membership changes take effect at this step boundary, before the release.
        for d in dead.drain(..) {
            tracing::warn!(agent = d, step = k, "agent left the swarm");
            send(control, ex.run, k, Command::Members { dead: d })?;
            gone.push(d);
        }
        let mut rejoining: Vec<u32> = a.rejoin_at.iter().filter(|x| x.0 == k).map(|x| x.1).collect();
        rejoining.sort_unstable();
        if a.pause_at.contains(&k) || !rejoining.is_empty() {
            pause(k, &gone)?;
        }
        if !rejoining.is_empty() {
            rejoin(
                a,
                ex,
                control,
                states,
                agents,
                plant,
                wake,
                k,
                n,
                &rejoining,
                &mut gone,
                &mut done,
                &mut dead,
                &mut counter.quiet,
                rep,
            )?;
        }
        let last = k == r.steps;
        send(control, ex.run, k, Command::Step { last })?;
        agents.notify()?;
        // Counted while the agents compute step k, off the critical path: every broadcast of
        // step k − 1 was published before its sender's control, hence before the plant's
        // states of k, which are here (with the quiet set of k − 1).
        if k > 0 {
            counter.collect(broadcasts, ex, k - 1, false, log, rep)?;
        }
        wait_states(
            a,
            ex,
            states,
            wake,
            k + 1,
            &mut done,
            &mut dead,
            &mut counter.quiet,
            rep,
        )?;
        rep.steps_done = k;
        if done {
            break;
        }
    }
    // The broadcasts of the last step run (the states after it are here): every service.
    counter.collect(broadcasts, ex, rep.steps_done, true, log, rep)
}

/// Counts the broadcasts the coordinator really receives, one step behind the release, and
/// writes them to `triggers.csv` in step and UAV order (as the in-process run does).
#[derive(Default)]
struct BroadcastCounter {
    /// Samples of the step after the one being counted: fast agents already sent them.
    early: Vec<Broadcast>,
    /// The step being counted.
    ready: Vec<Broadcast>,
    /// The quiet set of the latest states (agents known to have sent nothing at the step
    /// before): their services are not read.
    quiet: Vec<u8>,
}

impl BroadcastCounter {
    /// Drains the broadcast service of every agent not in the quiet set of `step` (`all`:
    /// every agent) and logs all broadcasts of `step` (complete by then); those of `step + 1`
    /// wait for the next call, any other is rejected — so a sample the quiet set wrongly left
    /// unread shows up as rejected and breaks the launcher's count check.
    fn collect(
        &mut self,
        subs: &mut [dstc_transport::Subscriber],
        ex: &Expect,
        step: u64,
        all: bool,
        log: &mut TriggerLog,
        rep: &mut CoordinatorReport,
    ) -> Result<()> {
        let mut ready = std::mem::take(&mut self.ready);
        ready.clear();
        // This step's samples that came with the last drain (their senders were a step ahead).
        ready.extend(self.early.drain(..).filter(|b| b.step == step));
        for (i, sub) in subs.iter_mut().enumerate() {
            if !all && is_quiet(&self.quiet, i as u32 + 1) {
                continue;
            }
            sub.drain(|bytes| match AgentMsg::decode(bytes, ex) {
                Ok(m) => match m.as_broadcast() {
                    // A sample on agent j's service must come from j and be of this step (or,
                    // from an agent already done with the next one, of the next).
                    b if b.uav as usize == i + 1 && b.step == step => ready.push(b),
                    b if b.uav as usize == i + 1 && b.step == step + 1 => self.early.push(b),
                    _ => rep.rejected += 1,
                },
                Err(_) => rep.rejected += 1,
            })?;
        }
        ready.sort_by_key(|b| b.uav);
        for b in &ready {
            rep.broadcast_samples += 1;
            for c in 0..4 {
                if b.mask & (1 << c) != 0 {
                    rep.received[b.uav as usize - 1][c] += 1;
                }
            }
            log.broadcast(b).context("triggers.csv")?;
        }
        self.ready = ready;
        Ok(())
    }
}

/// Holds the run at the boundary of step `k`: tells the launcher on stdout (`PAUSE k`) and
/// waits for its `GO` on stdin (the launcher kills agents there). EOF — the launcher is gone —
/// ends the run.
fn pause(k: u64, gone: &[u32]) -> Result<()> {
    use std::io::{BufRead, Write};
    let mut out = std::io::stdout().lock();
    let gone: Vec<String> = gone.iter().map(|g| g.to_string()).collect();
    // The launcher starts restarted agents from this membership (`--dead`).
    writeln!(
        out,
        "PAUSE {k} DEAD {}",
        if gone.is_empty() { "-".into() } else { gone.join(",") }
    )?;
    out.flush()?;
    let mut line = String::new();
    std::io::stdin().lock().read_line(&mut line)?;
    if line.trim() != "GO" {
        bail!("paused at step {k}: the launcher went away");
    }
    Ok(())
}

/// Takes restarted agents back at the boundary of step `k`: waits (bounded by the start-up
/// timeout) until every live agent's waiter exists — the new processes open theirs last —
/// then announces each rejoin and waits for the plant's re-published states of `k`, which
/// the new processes did not exist to receive.
#[allow(clippy::too_many_arguments)]
fn rejoin(
    a: &Args,
    ex: &Expect,
    control: &mut Publisher,
    states: &mut dstc_transport::Subscriber,
    agents: &dstc_transport::Notifier,
    plant: &dstc_transport::Notifier,
    wake: &mut dstc_transport::Waiter,
    k: u64,
    n: usize,
    ids: &[u32],
    gone: &mut Vec<u32>,
    done: &mut bool,
    dead: &mut Vec<u32>,
    quiet: &mut Vec<u8>,
    rep: &mut CoordinatorReport,
) -> Result<()> {
    for id in ids {
        if !gone.contains(id) {
            bail!("step {k}: agent {id} cannot rejoin: it has not left the swarm");
        }
    }
    gone.retain(|g| !ids.contains(g));
    let live = n - gone.len();
    let start = Instant::now();
    loop {
        let na = agents.counts().receivers;
        if na >= live {
            break;
        }
        if start.elapsed() > a.node.startup_timeout() {
            bail!(
                "step {k}: restarted agent(s) {ids:?} not up after {:?} ({na} of {live} agents)",
                a.node.startup_timeout()
            );
        }
        if wake.wait(Duration::from_millis(2))? == WaitOutcome::Interrupted {
            bail!("interrupted while agents {ids:?} rejoin");
        }
    }
    for &id in ids {
        tracing::warn!(agent = id, step = k, "agent rejoined the swarm");
        send(control, ex.run, k, Command::Joined { id })?;
    }
    plant.notify()?;
    // The plant answers with the states of step k (bounded by the step timeout).
    wait_states(a, ex, states, wake, k, done, dead, quiet, rep)
}

/// Waits until the plant published the states of `step` (or says it is done); keeps their
/// quiet set in `quiet`.
#[allow(clippy::too_many_arguments)]
fn wait_states(
    a: &Args,
    ex: &Expect,
    states: &mut dstc_transport::Subscriber,
    wake: &mut dstc_transport::Waiter,
    step: u64,
    done: &mut bool,
    dead: &mut Vec<u32>,
    quiet: &mut Vec<u8>,
    rep: &mut CoordinatorReport,
) -> Result<()> {
    let deadline = Instant::now() + a.node.step_timeout();
    loop {
        let mut got = false;
        states.drain(|bytes| match StatesMsg::head(bytes, ex) {
            Ok((h, StatesKind::States, newly_dead)) if h.step == step => {
                got = true;
                rep.states_received += 1;
                dead.extend(newly_dead.iter().copied().filter(|&d| d != 0));
                quiet.clear();
                quiet.extend_from_slice(StatesMsg::quiet(bytes, ex).unwrap_or_default());
            }
            Ok((_, StatesKind::Done, _)) => *done = true,
            Ok(_) | Err(_) => rep.rejected += 1,
        })?;
        if got || *done {
            return Ok(());
        }
        match wake.wait(deadline.saturating_duration_since(Instant::now()))? {
            WaitOutcome::Notified => {}
            WaitOutcome::TimedOut => bail!(
                "no states for step {step} from the plant within {:?}",
                a.node.step_timeout()
            ),
            WaitOutcome::Interrupted => bail!("interrupted at step {step}"),
        }
    }
}

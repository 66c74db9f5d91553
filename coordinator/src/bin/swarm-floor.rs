//! `swarm-floor` — the IPC floor of the lockstep loop: the same hops as the real system
//! (coordinator → N agents → plant → coordinator, and the broadcast services of the graph)
//! over `dstc_transport`, no physics, no control, no files.
//!
//! ```text
//! swarm-floor --agents 10 --steps 6000 [--pin none|one-core|spread] [--wait block|spin-then-block]
//!             [--topology ring] [--broadcast-every 18] [--agents-per-process 1]
//! {"agents":10,"steps":6000,"us_per_step":201.3,"p50_us":..,"p99_us":..,"pin":"none","wait":"block",...}
//! ```
//! As in a real run, every agent has its own broadcast service, subscribed by its neighbours
//! and the coordinator. With `--broadcast-every P` each agent publishes a sample every P steps
//! (staggered by id); `swarm bench` passes the rate its multi-process run of the same N really
//! had. Each step an agent drains the services of the neighbours that sent in the step before,
//! and the coordinator those of every agent that did, after the release (a real run reads who
//! sent off the states' quiet set; here the schedule says it), then all of them at the end.
//! With `--agents-per-process K` an agent process hosts K agents as `swarm-agent --count K`
//! does: one node with the control and states subscriptions, one controls publisher and the
//! waiter, and for each hosted agent a node of its own with its broadcast ports; one
//! notification of the plant per process and step.
//!
//! The launcher re-executes itself once per process (`--role coordinator|plant|agent`), reaps
//! every child, kills the others as soon as one fails, and removes the run's stale resources.
//! Every wait has a deadline (`--timeout-ms`, 2 s): a lost process makes the others exit with
//! an error instead of hanging.

use std::io::Read;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, ValueEnum};
use dstc_core::control::Broadcast;
use dstc_core::scenario::{Topology, TopologyKind};
use dstc_protocol::msg::{AgentMsg, ControlsMsg, Header};
use dstc_transport::{
    cleanup_run_as, dead_nodes_as, Endpoint, Flavor, Futex, Publisher, Role, Socket, Subscriber, Topic,
    TransportConfig, WaitOutcome, WaitPolicy, Waiter, Wake,
};

/// The step number that tells everybody to stop.
const STOP: u64 = u64::MAX;
/// Bytes of a real agent's samples in a run tagged `run` at step `step`: its control (header,
/// controls and the telemetry of the row, ≈ 310 B) and a broadcast (header, mask, four
/// values), as `dstc_protocol::msg` encodes them. Floor samples are this long (the floor writes only
/// id and step into them; decoding them is the real run's work, not IPC).
fn real_sample_lens(run: u64, id: u32, step: u64) -> Result<(usize, usize)> {
    let mut buf = [0u8; 4096];
    let header = Header { run, step, sender: id };
    let control = ControlsMsg {
        header,
        controls: Default::default(),
        telemetry: Default::default(),
        violation: None,
    }
    .encode(&mut buf)
    .map_err(|e| anyhow!("encode a control: {e}"))?;
    let b = Broadcast {
        uav: id,
        step,
        mask: 0b1111,
        values: [0.0; 4],
    };
    let broadcast = AgentMsg::broadcast(run, &b)
        .encode(&mut buf)
        .map_err(|e| anyhow!("encode a broadcast: {e}"))?;
    Ok((control.max(12), broadcast.max(12)))
}
/// f64 per UAV state.
const STATE_F64: usize = 12;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Pin {
    /// leave scheduling to the kernel
    None,
    /// every process on the first allowed CPU
    OneCore,
    /// processes round-robin over the allowed CPUs
    Spread,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum WaitMode {
    /// block in the kernel at once
    Block,
    /// poll with sched_yield for --spin-us, then block
    SpinThenBlock,
}

fn pin_name(p: Pin) -> &'static str {
    match p {
        Pin::None => "none",
        Pin::OneCore => "one-core",
        Pin::Spread => "spread",
    }
}

fn wait_name(w: WaitMode) -> &'static str {
    match w {
        WaitMode::Block => "block",
        WaitMode::SpinThenBlock => "spin-then-block",
    }
}

/// The iceoryx2 service type of every process (`dstc_transport::Flavor`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Trigger {
    /// the transport of `swarm run`: events through a futex word in shared memory
    Futex,
    /// iceoryx2's stock `ipc::Service`: events through a Unix datagram socket
    Socket,
}

fn trigger_name(t: Trigger) -> &'static str {
    match t {
        Trigger::Futex => Futex::NAME,
        Trigger::Socket => Socket::NAME,
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum RoleArg {
    Coordinator,
    Plant,
    Agent,
}

#[derive(Debug, Parser)]
#[command(about = "Bare iceoryx2 lockstep loop: the IPC floor of one swarm step")]
struct Cli {
    /// number of agents N
    #[arg(long, default_value_t = 3)]
    agents: usize,
    /// agents hosted by one agent process (as `swarm run --agents-per-process K`)
    #[arg(long, default_value_t = 1)]
    agents_per_process: usize,
    /// timed steps
    #[arg(long, default_value_t = 6000)]
    steps: u64,
    /// untimed steps before the timed ones
    #[arg(long, default_value_t = 200)]
    warmup: u64,
    #[arg(long, value_enum, default_value_t = Pin::None)]
    pin: Pin,
    #[arg(long, value_enum, default_value_t = WaitMode::Block)]
    wait: WaitMode,
    /// spin budget of --wait spin-then-block, µs
    #[arg(long, default_value_t = 30)]
    spin_us: u64,
    /// how events wake a process: `futex` (the transport `swarm run` uses) or `socket`
    /// (iceoryx2's stock service, for reference)
    #[arg(long, value_enum, default_value_t = Trigger::Futex)]
    trigger: Trigger,
    /// communication graph of the broadcasts: star, line, ring, complete, random
    #[arg(long, default_value = "ring", value_parser = parse_topology)]
    topology: TopologyKind,
    /// seed of a random graph
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// every agent publishes a broadcast sample every this many steps, staggered by id
    /// (0: none); `swarm bench` passes the rate its multi-process run really had
    #[arg(long, default_value_t = 0)]
    broadcast_every: u64,
    /// deadline of every wait within the run, ms
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
    /// deadline of the start-up (all processes up and connected), ms
    #[arg(long, default_value_t = 60_000)]
    startup_ms: u64,
    /// internal: the role of a child process
    #[arg(long, value_enum, hide = true)]
    role: Option<RoleArg>,
    /// internal: the first agent id (1-based) of an agent process
    #[arg(long, hide = true, default_value_t = 0)]
    id: u32,
    /// internal: run id shared by the children
    #[arg(long, hide = true)]
    run_id: Option<String>,
}

/// One process per agent: more than this would take the machine down rather than measure it.
const MAX_AGENTS: usize = 1000;

fn main() -> ExitCode {
    let cli: Cli = dstc_node::parse_cli();
    // As `swarm run`'s processes: a shell's soft limit (often 1024) is too low at large N.
    dstc_node::raise_open_files_limit();
    if cli.role.is_none() && (!(1..=MAX_AGENTS).contains(&cli.agents) || cli.steps == 0) {
        // Bad input, like a bad flag: one line, exit 2, nothing started.
        eprintln!(
            "error: --agents must be in 1..={MAX_AGENTS} and --steps at least 1 (got {} and {})",
            cli.agents, cli.steps
        );
        return ExitCode::from(2);
    }
    if cli.role.is_none() && !(1..=cli.agents).contains(&cli.agents_per_process) {
        eprintln!(
            "error: --agents-per-process must be in 1..={} (the number of agents; got {})",
            cli.agents, cli.agents_per_process
        );
        return ExitCode::from(2);
    }
    let result = match (cli.role, cli.run_id.clone()) {
        (None, _) => launcher(&cli),
        (Some(role), Some(run_id)) => match cli.trigger {
            Trigger::Futex => child::<Futex>(&cli, role, &run_id),
            Trigger::Socket => child::<Socket>(&cli, role, &run_id),
        },
        (Some(_), None) => Err(anyhow!("--role needs --run-id")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let who = match cli.role {
                None => "launcher".to_string(),
                Some(RoleArg::Agent) => format!("agent-{}", cli.id),
                Some(r) => format!("{r:?}").to_lowercase(),
            };
            eprintln!("swarm-floor {who}: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn parse_topology(s: &str) -> Result<TopologyKind, String> {
    match s.parse::<TopologyKind>()? {
        TopologyKind::Edges | TopologyKind::Matrix => Err(format!("{s}: needs a scenario file")),
        k => Ok(k),
    }
}

// ---------------------------------------------------------------- launcher

fn launcher(cli: &Cli) -> Result<()> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let run_id = format!("floor-{}-{nanos:x}", std::process::id());
    let exe = std::env::current_exe().context("locating own executable")?;

    let mut children: Vec<(String, Child)> = Vec::new();
    let spawn = |role: RoleArg, id: u32, piped: bool| -> Result<Child> {
        let mut cmd = Command::new(&exe);
        cmd.arg("--role")
            .arg(format!("{role:?}").to_lowercase())
            .args(["--id", &id.to_string(), "--run-id", &run_id])
            .args(["--agents", &cli.agents.to_string()])
            .args(["--agents-per-process", &cli.agents_per_process.to_string()])
            .args(["--steps", &cli.steps.to_string()])
            .args(["--warmup", &cli.warmup.to_string()])
            .args(["--spin-us", &cli.spin_us.to_string()])
            .args(["--timeout-ms", &cli.timeout_ms.to_string()])
            .args(["--startup-ms", &cli.startup_ms.to_string()])
            .args(["--pin", pin_name(cli.pin)])
            .args(["--topology", &format!("{:?}", cli.topology).to_lowercase()])
            .args(["--seed", &cli.seed.to_string()])
            .args(["--broadcast-every", &cli.broadcast_every.to_string()])
            .args(["--wait", wait_name(cli.wait)])
            .args(["--trigger", trigger_name(cli.trigger)])
            .stdin(Stdio::null())
            .stdout(if piped { Stdio::piped() } else { Stdio::null() });
        cmd.spawn().with_context(|| format!("spawning {role:?} {id}"))
    };

    let outcome = (|| -> Result<String> {
        children.push(("plant".into(), spawn(RoleArg::Plant, 0, false)?));
        for id in (1..=cli.agents as u32).step_by(cli.agents_per_process) {
            children.push((format!("agent-{id}"), spawn(RoleArg::Agent, id, false)?));
        }
        children.push(("coordinator".into(), spawn(RoleArg::Coordinator, 0, true)?));
        supervise(cli, &mut children)
    })();

    // Whatever happened: no child survives the launcher, every child is reaped (an unreaped
    // zombie keeps its node lock and is never seen as dead), stale resources are removed.
    for (_, child) in &mut children {
        if matches!(child.try_wait(), Ok(None)) {
            let _ = child.kill();
        }
        let _ = child.wait();
    }
    let cleaned = match cli.trigger {
        Trigger::Futex => cleanup_run_as::<Futex>(&run_id),
        Trigger::Socket => cleanup_run_as::<Socket>(&run_id),
    };
    match cleaned {
        Ok(0) => {}
        Ok(n) => eprintln!("swarm-floor launcher: removed {n} dead node(s) of {run_id}"),
        Err(e) => eprintln!("swarm-floor launcher: cleanup of {run_id} failed: {e}"),
    }

    let line = outcome?;
    println!("{line}");
    Ok(())
}

/// Waits for all children; fails fast when one fails. Returns the coordinator's output line.
fn supervise(cli: &Cli, children: &mut [(String, Child)]) -> Result<String> {
    let budget = Duration::from_millis(cli.startup_ms)
        + Duration::from_millis(cli.timeout_ms) * 2
        + Duration::from_micros(50_000) * cli.agents as u32
        + Duration::from_millis(20) * (cli.steps + cli.warmup).min(1 << 24) as u32;
    let start = Instant::now();
    let mut done = vec![false; children.len()];
    loop {
        for (i, (name, child)) in children.iter_mut().enumerate() {
            if done[i] {
                continue;
            }
            if let Some(status) = child.try_wait().with_context(|| format!("polling {name}"))? {
                if !status.success() {
                    bail!("{name} exited with {status}");
                }
                done[i] = true;
            }
        }
        if done.iter().all(|d| *d) {
            break;
        }
        if start.elapsed() > budget {
            bail!("run did not finish within {budget:?}");
        }
        // As quiet as `swarm run`'s launcher (it sleeps up to 50 ms between events): a launcher
        // waking every few ms preempts the loop it measures.
        std::thread::sleep(Duration::from_millis(50));
    }
    let (_, coordinator) = children.last_mut().ok_or_else(|| anyhow!("no coordinator"))?;
    let mut out = String::new();
    coordinator
        .stdout
        .take()
        .ok_or_else(|| anyhow!("coordinator stdout missing"))?
        .read_to_string(&mut out)
        .context("reading coordinator output")?;
    out.lines()
        .last()
        .map(str::to_owned)
        .ok_or_else(|| anyhow!("coordinator printed nothing"))
}

// ---------------------------------------------------------------- children

fn child<F: Flavor>(cli: &Cli, role: RoleArg, run_id: &str) -> Result<()> {
    // process index for pinning: coordinator 0, plant 1, agent process p (0-based) → p + 2
    let k = cli.agents_per_process.clamp(1, cli.agents.max(1));
    let index = match role {
        RoleArg::Coordinator => 0,
        RoleArg::Plant => 1,
        RoleArg::Agent => (cli.id as usize).saturating_sub(1) / k + 2,
    };
    pin_self(cli.pin, index)?;
    let graph = Topology {
        kind: cli.topology,
        ..Topology::default()
    }
    .build(cli.agents, cli.seed)
    .map_err(|e| anyhow!("--topology: {e}"))?;
    let mut cfg = TransportConfig::new(run_id, cli.agents);
    // Broadcast services sized as `swarm run` sizes them (by the largest degree).
    cfg.max_degree = graph
        .neighbours
        .iter()
        .map(Vec::len)
        .max()
        .unwrap_or(0)
        .min(cli.agents.saturating_sub(1));
    // As `dstc_node::transport_config`: the readers of control and states are the agent
    // processes, and each controls publisher sends one sample per hosted agent.
    cfg.agent_processes = cli.agents.div_ceil(k);
    cfg.controls_per_step = k;
    let policy = match cli.wait {
        WaitMode::Block => WaitPolicy::Block,
        WaitMode::SpinThenBlock => WaitPolicy::SpinThenBlock(Duration::from_micros(cli.spin_us)),
    };
    let timeout = Duration::from_millis(cli.timeout_ms);
    let startup = Duration::from_millis(cli.startup_ms);
    match role {
        RoleArg::Coordinator => coordinator::<F>(cli, &cfg, policy, timeout, startup),
        RoleArg::Plant => plant::<F>(&cfg, policy, timeout, startup),
        RoleArg::Agent => {
            let first = cli.id.max(1);
            let last = (first as usize + k - 1).min(cli.agents) as u32;
            let hosted: Vec<(u32, Vec<u32>)> = (first..=last)
                .map(|id| (id, graph.neighbours[id as usize - 1].iter().map(|e| e.0).collect()))
                .collect();
            agent::<F>(&hosted, cli.broadcast_every, &cfg, policy, timeout, startup)
        }
    }
}

fn u64_at(bytes: &[u8], at: usize) -> Option<u64> {
    let b = bytes.get(at..at + 8)?;
    let mut a = [0u8; 8];
    a.copy_from_slice(b);
    Some(u64::from_le_bytes(a))
}

/// Waits for a notification; a timeout or a termination request is an error.
fn wait_or_fail<F: Flavor>(w: &mut Waiter<F>, timeout: Duration, what: &str, run_id: &str) -> Result<()> {
    match w.wait(timeout)? {
        WaitOutcome::Notified => Ok(()),
        WaitOutcome::Interrupted => bail!("interrupted while waiting for {what}"),
        WaitOutcome::TimedOut => {
            let dead = dead_nodes_as::<F>(run_id).unwrap_or_default();
            bail!("no {what} within {timeout:?} (dead nodes: {dead:?})")
        }
    }
}

fn coordinator<F: Flavor>(
    cli: &Cli,
    cfg: &TransportConfig,
    policy: WaitPolicy,
    timeout: Duration,
    startup: Duration,
) -> Result<()> {
    let n = cfg.agents;
    let procs = cfg.agent_processes;
    let ep = Endpoint::<F>::open_as(cfg, Role::Coordinator)?;
    let mut states = ep.subscriber(Topic::States)?;
    let mut wake_me = ep.waiter(Wake::Coordinator)?;
    wake_me.set_policy(policy);
    let mut control = ep.publisher(Topic::Control)?;
    let wake_agents = ep.notifier(Wake::Agents)?;
    // As the real coordinator: every agent's broadcast service, counted after each step its
    // sender sent in.
    let mut broadcasts = (1..=n as u32)
        .map(|id| ep.subscriber(Topic::BroadcastFrom(id)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut received = 0u64;

    // Start-up barrier. Agents create their waiter last, the plant its publisher and notifier
    // last, so these counts mean "every process has all its ports".
    let t0 = Instant::now();
    loop {
        let agents_ready = wake_agents.counts().receivers >= procs && control.counts().receivers >= procs;
        let plant_ready = states.counts().senders >= 1 && wake_me.counts().senders >= 1;
        if agents_ready && plant_ready {
            break;
        }
        if t0.elapsed() > startup {
            bail!(
                "start-up barrier: {} of {procs} agent processes and plant={plant_ready} after {startup:?}",
                wake_agents.counts().receivers
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    }

    let total = cli.warmup + cli.steps;
    let mut lat_ns: Vec<u64> = Vec::with_capacity(cli.steps as usize);
    let mut timed_start = Instant::now();
    for k in 0..total {
        if k == cli.warmup {
            timed_start = Instant::now();
        }
        let t = Instant::now();
        control.send(&k.to_le_bytes())?;
        wake_agents.notify()?;
        // Count the previous step's broadcasts while the agents work, polling only the
        // senders that broadcast then (the real coordinator reads that off the states header).
        if k > 0 {
            for (j, sub) in (1..).zip(broadcasts.iter_mut()) {
                if sends_at(k - 1, j, cli.broadcast_every) {
                    received += sub.drain(|_| {})? as u64;
                }
            }
        }
        // wait for the plant's states of step k
        let mut got = false;
        while !got {
            wait_or_fail(&mut wake_me, timeout, &format!("states of step {k}"), &cfg.run_id)?;
            states.drain(|b| got |= u64_at(b, 0) == Some(k))?;
        }
        if k >= cli.warmup {
            lat_ns.push(t.elapsed().as_nanos() as u64);
        }
    }
    let elapsed = timed_start.elapsed();
    control.send(&STOP.to_le_bytes())?;
    wake_agents.notify()?;
    // The last step's broadcasts (and any the schedule did not announce: there must be none).
    for sub in broadcasts.iter_mut() {
        received += sub.drain(|_| {})? as u64;
    }

    lat_ns.sort_unstable();
    let pct = |p: f64| {
        let i = ((lat_ns.len() as f64 - 1.0) * p).round() as usize;
        lat_ns.get(i).copied().unwrap_or(0) as f64 / 1000.0
    };
    let pin = pin_name(cli.pin);
    let wait = match cli.wait {
        WaitMode::Block => "block".to_string(),
        WaitMode::SpinThenBlock => format!("spin-then-block-{}us", cli.spin_us),
    };
    let (control_bytes, broadcast_bytes) = real_sample_lens(dstc_protocol::msg::run_tag(&cfg.run_id), 1, 1000)?;
    println!(
        "{{\"agents\":{n},\"agents_per_process\":{},\"steps\":{},\"us_per_step\":{:.1},\"p50_us\":{:.1},\"p99_us\":{:.1},\"pin\":\"{pin}\",\"wait\":\"{wait}\",\"trigger\":\"{}\",\"topology\":\"{:?}\",\"broadcast_every\":{},\"broadcasts\":{received},\"control_bytes\":{control_bytes},\"broadcast_bytes\":{broadcast_bytes}}}",
        cli.agents_per_process,
        cli.steps,
        elapsed.as_secs_f64() * 1e6 / cli.steps as f64,
        pct(0.5),
        pct(0.99),
        trigger_name(cli.trigger),
        cli.topology,
        cli.broadcast_every,
    );
    Ok(())
}

/// One hosted agent's broadcast ports, on its own node (kept alive by `_ep`).
struct HostedPorts<F: Flavor> {
    id: u32,
    neighbours: Vec<u32>,
    inbound: Vec<Subscriber<F>>,
    outbound: Publisher<F>,
    broadcast_len: usize,
    control_len: usize,
    _ep: Option<Endpoint<F>>,
}

/// An agent process hosting `hosted` (id, neighbours): the shared ports on the first agent's
/// node, the broadcast ports on each agent's own.
fn agent<F: Flavor>(
    hosted: &[(u32, Vec<u32>)],
    broadcast_every: u64,
    cfg: &TransportConfig,
    policy: WaitPolicy,
    timeout: Duration,
    startup: Duration,
) -> Result<()> {
    let Some((first_id, _)) = hosted.first() else {
        bail!("an agent process with no agents");
    };
    let ep = Endpoint::<F>::open_as(cfg, Role::Agent(*first_id))?;
    let mut control = ep.subscriber(Topic::Control)?;
    let mut states = ep.subscriber(Topic::States)?;
    let mut controls = ep.publisher(Topic::Controls)?;
    let mut ports = Vec::with_capacity(hosted.len());
    for (i, (id, neighbours)) in hosted.iter().enumerate() {
        let own = if i == 0 {
            None
        } else {
            Some(Endpoint::<F>::open_as(cfg, Role::Agent(*id))?)
        };
        let node = own.as_ref().unwrap_or(&ep);
        // As a real agent: its own broadcast service, and its neighbours' (read after their
        // sends). A step number of the same varint length as the paper run's (128..16384).
        let (control_len, broadcast_len) = real_sample_lens(dstc_protocol::msg::run_tag(&cfg.run_id), *id, 1000)?;
        let inbound = neighbours
            .iter()
            .map(|&j| node.subscriber(Topic::BroadcastFrom(j)))
            .collect::<Result<Vec<_>, _>>()?;
        let outbound = node.publisher(Topic::BroadcastFrom(*id))?;
        ports.push(HostedPorts {
            id: *id,
            neighbours: neighbours.clone(),
            inbound,
            outbound,
            broadcast_len,
            control_len,
            _ep: own,
        });
    }
    let wake_plant = ep.notifier(Wake::Plant)?;
    let mut wake_me = ep.waiter(Wake::Agents)?; // last: the coordinator's barrier counts it
    wake_me.set_policy(policy);

    let mut first = true;
    loop {
        let limit = if first { startup } else { timeout };
        wait_or_fail(&mut wake_me, limit, "step release", &cfg.run_id)?;
        let mut released: [Option<u64>; 4] = [None; 4];
        let mut count = 0;
        let mut overflow = false;
        control.drain(|b| {
            if let Some(step) = u64_at(b, 0) {
                match released.get_mut(count) {
                    Some(slot) => *slot = Some(step),
                    None => overflow = true,
                }
                count += 1;
            }
        })?;
        if overflow {
            bail!("more than 4 control messages in one wake: lockstep broken");
        }
        // the states of the previous step, as a real agent would read them
        drain_discard(&mut states)?;
        for step in released.iter().flatten().copied() {
            first = false;
            for h in ports.iter_mut() {
                // Only the neighbours that broadcast in the previous step (a real agent reads
                // that off the states header).
                for (sub, &j) in h.inbound.iter_mut().zip(&h.neighbours) {
                    if step != STOP && step > 0 && sends_at(step - 1, j, broadcast_every) {
                        drain_discard(sub)?;
                    }
                }
                let (id, broadcast_len, control_len) = (h.id, h.broadcast_len, h.control_len);
                if step != STOP && sends_at(step, id, broadcast_every) {
                    h.outbound.send_with(broadcast_len, |buf| {
                        buf[..4].copy_from_slice(&id.to_le_bytes());
                        buf[4..12].copy_from_slice(&step.to_le_bytes());
                        Ok::<_, std::convert::Infallible>(broadcast_len)
                    })?;
                }
                controls.send_with(control_len, |buf| {
                    buf[..4].copy_from_slice(&id.to_le_bytes());
                    buf[4..12].copy_from_slice(&step.to_le_bytes());
                    Ok::<_, std::convert::Infallible>(control_len)
                })?;
                if step == STOP {
                    // One stop per process is enough for the plant.
                    break;
                }
            }
            wake_plant.notify()?;
            if step == STOP {
                return Ok(());
            }
        }
    }
}

/// Whether agent `id` publishes a broadcast at `step` (every `every` steps, staggered by id).
fn sends_at(step: u64, id: u32, every: u64) -> bool {
    every > 0 && (step + id as u64).is_multiple_of(every)
}

fn drain_discard<F: Flavor>(sub: &mut Subscriber<F>) -> Result<usize> {
    Ok(sub.drain(|_| {})?)
}

fn plant<F: Flavor>(cfg: &TransportConfig, policy: WaitPolicy, timeout: Duration, startup: Duration) -> Result<()> {
    let n = cfg.agents;
    let ep = Endpoint::<F>::open_as(cfg, Role::Plant)?;
    let mut controls = ep.subscriber(Topic::Controls)?;
    let mut wake_me = ep.waiter(Wake::Plant)?;
    wake_me.set_policy(policy);
    // last: the coordinator's barrier counts these
    let mut states = ep.publisher(Topic::States)?;
    let wake_coordinator = ep.notifier(Wake::Coordinator)?;

    let mut seen = vec![false; n];
    let mut have = 0usize;
    let mut stops = 0usize;
    let mut expected = 0u64;
    let mut state = vec![0.0f64; n * STATE_F64];
    loop {
        let limit = if expected == 0 { startup } else { timeout };
        wait_or_fail(&mut wake_me, limit, "agent controls", &cfg.run_id)?;
        let mut bad: Option<String> = None;
        controls.drain(|b| {
            let id = b
                .get(..4)
                .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize);
            match (id, u64_at(b, 4)) {
                (_, Some(STOP)) => stops += 1,
                (Some(id), Some(step)) if (1..=n).contains(&id) && step == expected => {
                    if !seen[id - 1] {
                        seen[id - 1] = true;
                        have += 1;
                    }
                }
                other => bad = Some(format!("unexpected control {other:?} in step {expected}")),
            }
        })?;
        if let Some(msg) = bad {
            bail!(msg);
        }
        if stops > 0 {
            return Ok(());
        }
        if have == n {
            for (i, x) in state.iter_mut().enumerate() {
                *x = (expected as f64) + i as f64 * 1e-3;
            }
            states.send_with(8 + state.len() * 8, |buf| {
                buf[..8].copy_from_slice(&expected.to_le_bytes());
                for (chunk, x) in buf[8..].chunks_exact_mut(8).zip(&state) {
                    chunk.copy_from_slice(&x.to_le_bytes());
                }
                Ok::<_, std::convert::Infallible>(8 + state.len() * 8)
            })?;
            wake_coordinator.notify()?;
            seen.iter_mut().for_each(|s| *s = false);
            have = 0;
            expected += 1;
        }
    }
}

// ---------------------------------------------------------------- pinning

/// CPUs this process may run on.
fn allowed_cpus() -> Result<Vec<usize>> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most size_of bytes.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        bail!("sched_getaffinity: {}", std::io::Error::last_os_error());
    }
    let cpus: Vec<usize> = (0..libc::CPU_SETSIZE as usize)
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect();
    if cpus.is_empty() {
        bail!("sched_getaffinity returned no CPU");
    }
    Ok(cpus)
}

fn pin_self(pin: Pin, index: usize) -> Result<()> {
    let cpus = allowed_cpus()?;
    let cpu = match pin {
        Pin::None => return Ok(()),
        Pin::OneCore => cpus[0],
        Pin::Spread => cpus[index % cpus.len()],
    };
    // SAFETY: as above; CPU_SET only writes inside `set`.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    unsafe { libc::CPU_SET(cpu, &mut set) };
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc != 0 {
        bail!("sched_setaffinity(cpu {cpu}): {}", std::io::Error::last_os_error());
    }
    Ok(())
}

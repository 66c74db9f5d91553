//! The multi-process run: spawns the coordinator, the plant and one agent per UAV, watches
//! them, reaps every one, cleans the run's iceoryx2 resources and composes the summary from
//! the processes' reports. How its processes are laid out, started and torn down
//! ([`Launch`]) is shared with the IPC floor of `swarm bench`, which runs the same processes
//! with their null work under the same supervisor.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use dstc_core::scenario::Resolved;
use dstc_node as node;
use dstc_rundir::compose_summary;
use dstc_rundir::output::ProcessUsage;
use dstc_rundir::output::{FaultKind, Mode, Status, Summary, Timing};
use dstc_rundir::report::{self, AgentReport, CoordinatorReport, PlantReport};

use crate::{Failure, ResultExt};

mod layout;
mod pause;
#[cfg(test)]
pub(crate) use layout::specs;
pub(crate) use layout::{placer, Bins, Launch, Spec};
use pause::PauseThread;

/// Options of a multi-process run beyond the scenario.
pub struct MultiOptions {
    pub realtime: f64,
    pub step_timeout_ms: u64,
    pub placement: node::Placement,
    /// Spin budget before blocking (µs); 0 blocks at once.
    pub spin_us: u64,
    /// `--kill`: agents to SIGKILL at step boundaries.
    pub kills: Vec<dstc_core::sim::Kill>,
    /// `--restart`: agents to start again at step boundaries (each after a kill of it).
    pub restarts: Vec<dstc_core::sim::Restart>,
    /// `--agents-per-process K`: agent controllers hosted per agent process.
    pub agents_per_process: usize,
    /// `--trajectory-writes`, resolved.
    pub trajectory_writes: node::TrajectoryWrites,
}

/// How to start an agent process again at a `--restart` (everything but its id and step).
struct Respawn {
    bin: PathBuf,
    /// Arguments after `--id ID --rejoin-at K --dead …`; the placement is appended per id.
    common: Vec<String>,
    place: Box<dyn Fn(usize) -> Vec<String>>,
    logs: PathBuf,
}

/// A child process of the run.
pub(crate) struct Proc {
    name: String,
    child: Child,
    status: Option<std::process::ExitStatus>,
    /// When its exit was reaped.
    exited_unix_s: f64,
    /// Resource use reported by wait4(2) when it was reaped.
    usage: Option<ProcessUsage>,
}

impl Proc {
    /// Reaps the child if it has exited (or waits for it with `block`), recording its resource
    /// use. Uses wait4(2) directly: std's `try_wait` does not return the rusage.
    fn reap(&mut self, block: bool) -> std::io::Result<Option<std::process::ExitStatus>> {
        if self.status.is_some() {
            return Ok(self.status);
        }
        let mut raw = 0i32;
        // SAFETY: zeroed rusage is a valid value; wait4 on our own unreaped child pid.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let flags = if block { 0 } else { libc::WNOHANG };
        let pid = unsafe { libc::wait4(self.child.id() as i32, &mut raw, flags, &mut ru) };
        if pid < 0 {
            return Err(std::io::Error::last_os_error());
        }
        if pid == 0 {
            return Ok(None);
        }
        let st = <std::process::ExitStatus as std::os::unix::process::ExitStatusExt>::from_raw(raw);
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        self.usage = Some(ProcessUsage {
            name: self.name.clone(),
            pid: self.child.id(),
            peak_rss_kib: ru.ru_maxrss as u64,
            user_s: secs(ru.ru_utime),
            sys_s: secs(ru.ru_stime),
        });
        self.status = Some(st);
        self.exited_unix_s = node::unix_s();
        Ok(Some(st))
    }

    /// Its stdout, if piped and not taken yet: the caller reads it instead of the supervisor.
    pub(crate) fn take_stdout(&mut self) -> Option<std::process::ChildStdout> {
        self.child.stdout.take()
    }

    /// SIGKILL and reap.
    fn kill_and_reap(&mut self) {
        if self.status.is_none() {
            signal(self, libc::SIGKILL);
            let _ = self.reap(true);
        }
    }
}

/// A binary of the workspace: they live next to `swarm`.
pub fn binary(name: &str) -> Result<PathBuf, Failure> {
    let exe = std::env::current_exe().map_err(|e| Failure::run(format!("cannot locate swarm: {e}")))?;
    let p = exe.with_file_name(name);
    if p.exists() {
        Ok(p)
    } else {
        Err(Failure::run(format!(
            "{} not found next to {} (build with: cargo build --release --workspace)",
            name,
            exe.display()
        )))
    }
}

/// A run id unique on this machine: pid and clock.
pub fn new_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("swarm-{}-{:x}", std::process::id(), nanos & 0xff_ffff_ffff)
}

/// Where a child's stdout goes. Its stdin is always closed: nothing controls a process through
/// its standard streams (the pauses go over iceoryx2, `pause`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stdout {
    /// Into its log, with its stderr.
    Log,
    /// A pipe the caller reads ([`Proc::take_stdout`]): the floor's coordinator prints its
    /// result there.
    Piped,
}

/// Starts `bin args…` as the process `name`, its stderr into `logs/<log_name>.log`.
fn spawn(
    name: &str,
    log_name: &str,
    bin: &Path,
    args: &[String],
    logs: &Path,
    stdout: Stdout,
) -> Result<Proc, Failure> {
    let path = logs.join(format!("{log_name}.log"));
    let log = File::create(&path).run_context(|| format!("creating {}", path.display()))?;
    let mut cmd = Command::new(bin);
    // Own process group: a terminal's Ctrl-C reaches only the launcher, which then stops the
    // children with SIGTERM (handled by iceoryx2, so they leave nothing behind).
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let err = log.try_clone().run_context(|| format!("opening {}", path.display()))?;
    cmd.args(args).stdin(Stdio::null()).stderr(err);
    match stdout {
        Stdout::Log => cmd.stdout(log),
        Stdout::Piped => cmd.stdout(Stdio::piped()),
    };
    let child = cmd
        .spawn()
        .run_context(|| format!("cannot start {name} ({})", bin.display()))?;
    Ok(Proc {
        name: name.into(),
        child,
        status: None,
        exited_unix_s: 0.0,
        usage: None,
    })
}

fn signal(p: &Proc, sig: i32) {
    if p.status.is_none() {
        // SAFETY: kill(2) on a child we have not reaped yet, so the pid is still ours.
        unsafe {
            libc::kill(p.child.id() as i32, sig);
        }
    }
}

/// The coordinator's flags of a real run: pacing, the pauses of `--kill`, the rejoins of
/// `--restart`.
fn coordinator_args(opt: &MultiOptions) -> Vec<String> {
    let mut v = vec!["--realtime".to_string(), opt.realtime.to_string()];
    let mut pauses: Vec<u64> = opt.kills.iter().map(|k| k.step).collect();
    pauses.sort_unstable();
    pauses.dedup();
    if !pauses.is_empty() {
        v.push("--pause-at".into());
        v.push(pauses.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(","));
    }
    if !opt.restarts.is_empty() {
        v.push("--rejoin-at".into());
        v.push(
            opt.restarts
                .iter()
                .map(|x| format!("{}:{}", x.step, x.agent))
                .collect::<Vec<_>>()
                .join(","),
        );
    }
    v
}

/// Runs the scenario across processes, writing into `dir`. Returns the summary.
pub fn run(
    r: &Resolved,
    dir: &Path,
    opt: &MultiOptions,
    interrupted: &Arc<AtomicBool>,
    wall: Instant,
    progress: Option<indicatif::ProgressBar>,
) -> Result<Summary, Failure> {
    let s = &r.scenario;
    let n = s.agents;
    if s.comm_delay_steps == 0 {
        return Err(Failure::input(
            "comm_delay_steps = 0 needs --in-process (across processes a broadcast is used from the next step)",
        ));
    }
    let cpus = node::allowed_cpus().unwrap_or_else(|_| vec![0]);
    let place = placer(opt.placement, opt.spin_us, cpus);
    let mut launch = Launch::new(r, dir, opt.step_timeout_ms, opt.agents_per_process, place)?;
    launch.specs[0].args.extend(coordinator_args(opt));
    if opt.trajectory_writes == node::TrajectoryWrites::Deferred {
        launch.specs[1].args.push("--defer-trajectory".into());
    }
    let spawn_unix = node::unix_s();
    let mut procs = Vec::with_capacity(n + 2);
    let mut kills = KillLog::default();
    let events = Events::new();
    // The launcher takes part in a run with pauses: its end is open before the coordinator is.
    let pause = if opt.kills.is_empty() && opt.restarts.is_empty() {
        None
    } else {
        let cfg = node::transport_config(&launch.run_id, r, opt.agents_per_process);
        Some(PauseThread::start(cfg, events.tx.clone())?)
    };
    let supervisor = Supervisor {
        plan: &opt.kills,
        restarts: &opt.restarts,
        respawn: &launch.respawn,
        interrupted,
        progress: progress.as_ref(),
        plant_grace: plant_grace(r, opt.trajectory_writes),
        pause: pause.as_ref(),
    };
    let outcome = launch
        .spawn_logged(&mut procs)
        .and_then(|()| supervisor.supervise(&mut procs, &mut kills, events));
    if let Some(p) = pause {
        p.finish();
    }
    launch.tear_down(&mut procs, node::FlavorArg::Futex);
    let first_failure = outcome?;
    // Agents that ended by themselves before the end: when, for the detection latency.
    for p in procs.iter() {
        let Some(ids) = hosted_ids(&p.name) else { continue };
        if let Some(st) = p.status {
            for id in ids {
                if !st.success() && !kills.killed.iter().any(|(a, _, _)| *a == id) {
                    kills.died.push((id, p.exited_unix_s));
                }
            }
        }
    }
    let was_interrupted = interrupted.load(Ordering::SeqCst);
    let mut summary = summarize(r, dir, spawn_unix, wall, first_failure, was_interrupted, &kills)?;
    summary.processes = procs.iter().filter_map(|p| p.usage.clone()).collect();
    summary.policy = Some(dstc_rundir::output::RunPolicy {
        placement: opt.placement.name().into(),
        spin_us: opt.spin_us,
        agents_per_process: opt.agents_per_process,
        trajectory_writes: opt.trajectory_writes.name().into(),
    });
    Ok(summary)
}

/// The UAVs an agent process hosts, from its name: `agent-<id>` or `agents-<first>-<last>`.
fn hosted_ids(name: &str) -> Option<std::ops::RangeInclusive<u32>> {
    if let Some(id) = name.strip_prefix("agent-").and_then(|x| x.parse::<u32>().ok()) {
        return Some(id..=id);
    }
    let (a, b) = name.strip_prefix("agents-")?.split_once('-')?;
    Some(a.parse().ok()?..=b.parse().ok()?)
}

/// What the launcher did to and saw of the agents.
#[derive(Default)]
struct KillLog {
    /// `--kill`: (agent, step, unix time of the SIGKILL).
    killed: Vec<(u32, u64, f64)>,
    /// Agents that died otherwise: (agent, unix time their exit was reaped).
    died: Vec<(u32, f64)>,
}

/// How long a child may take to stop after our SIGTERM before it gets SIGKILL.
const STOP_GRACE: Duration = Duration::from_millis(1500);

/// The plant's [`STOP_GRACE`]; deferred, plus 10 µs per trajectory row the run can have: after
/// a stop it writes `trajectory.csv` from its spool (≈ 1.5–2 µs per row on this project's VM).
fn plant_grace(r: &Resolved, writes: node::TrajectoryWrites) -> Duration {
    match writes {
        node::TrajectoryWrites::Inline => STOP_GRACE,
        node::TrajectoryWrites::Deferred => {
            let rows = r.scenario.agents as u64 * (r.steps + 1);
            STOP_GRACE + Duration::from_micros(10 * rows)
        }
    }
}

/// What the supervision of a run's processes is given: the fault plan and how to start an
/// agent again, Ctrl-C, the progress bar, the plant's stop grace, and the launcher's end of the
/// pauses (in a run with kills or restarts).
struct Supervisor<'a> {
    plan: &'a [dstc_core::sim::Kill],
    restarts: &'a [dstc_core::sim::Restart],
    respawn: &'a Respawn,
    interrupted: &'a AtomicBool,
    progress: Option<&'a indicatif::ProgressBar>,
    plant_grace: Duration,
    pause: Option<&'a PauseThread>,
}

/// What the supervision loop has seen so far.
#[derive(Default)]
struct Seen {
    /// The first failure of the run (a coordinator's or plant's error exit, a broken pause link).
    failure: Option<String>,
    /// When the others were asked to stop (SIGTERM).
    stop_since: Option<Instant>,
    /// Agent processes that exited with an error, not asked to.
    agent_errors: usize,
}

/// The supervision loop's wake-ups: child exits (from [`spawn_exit_watch`]) and pauses (from
/// the [`PauseThread`]).
struct Events {
    tx: Sender<Event>,
    rx: Receiver<Event>,
}

impl Events {
    fn new() -> Self {
        let (tx, rx) = std::sync::mpsc::channel();
        Self { tx, rx }
    }
}

impl Supervisor<'_> {
    /// Waits for every child, reaping each at once (an unreaped zombie keeps its iceoryx2 lock
    /// and is never seen as dead). Serves the coordinator's pauses: kills the planned agents
    /// there, reaps them, starts the restarted ones, then lets it go on. An agent's death is a
    /// fault, not a failure; the coordinator's or the plant's is a failure: the others get
    /// SIGTERM, then SIGKILL. Returns the first failure.
    fn supervise(&self, procs: &mut Vec<Proc>, kills: &mut KillLog, events: Events) -> Result<Option<String>, Failure> {
        // Threads report pauses and child exits, so the loop sleeps until something happens (a
        // launcher waking every few ms costs the swarm's busy cores: see `SUPERVISE_TICK`).
        let Events { tx, rx } = events;
        let reaped = spawn_exit_watch(tx);
        let mut seen = Seen::default();
        let mut next: Option<Event> = None;
        loop {
            let mut exit_seen = false;
            for e in next.take().into_iter().chain(rx.try_iter()) {
                match e {
                    Event::Paused(p) => self.pause_at(procs, kills, &p)?,
                    Event::PauseFailed(why) => {
                        seen.failure
                            .get_or_insert(format!("launcher: the pause link failed: {why}"));
                    }
                    Event::ChildExited => exit_seen = true,
                }
            }
            // One waitid(2) says whether any child has exited; only then is each one polled (one
            // wait4 per child and millisecond would cost the busy cores ~4 % at N = 100).
            if exit_seen || some_child_exited() || seen.stop_since.is_some() {
                self.reap(procs, &mut seen)?;
            }
            if exit_seen {
                // The watch may look again (it waits for this, so a zombie is reported once).
                let _ = reaped.send(());
            }
            if procs.iter().all(|p| p.status.is_some()) {
                self.finish(&seen);
                return Ok(seen.failure);
            }
            if let Some(pb) = self.progress {
                pb.tick();
            }
            self.stop(procs, &mut seen);
            // A pause or a child's exit ends the wait at once.
            match rx.recv_timeout(SUPERVISE_TICK) {
                Ok(e) => next = Some(e),
                Err(RecvTimeoutError::Timeout) => {}
                // Both threads are gone (no child left, no pause link): keep reaping.
                Err(RecvTimeoutError::Disconnected) => std::thread::sleep(SUPERVISE_TICK),
            }
        }
    }

    /// The coordinator holds the run at `p.step`: kill and reap the agents planned there,
    /// start the restarted ones (from the membership `p.dead`), then let it go on. A failed
    /// start stops the run like a dead plant would: reported, not hidden.
    fn pause_at(&self, procs: &mut Vec<Proc>, kills: &mut KillLog, p: &dstc_transport::Paused) -> Result<(), Failure> {
        let step = p.step;
        for kill in self.plan.iter().filter(|k| k.step == step) {
            let name = format!("agent-{}", kill.agent);
            if let Some(proc) = procs.iter_mut().find(|q| q.name == name && q.status.is_none()) {
                let at = node::unix_s();
                proc.kill_and_reap();
                kills.killed.push((kill.agent, step, at));
                tracing::info!(agent = kill.agent, step, "killed");
            }
        }
        let gone: Vec<String> = p.dead.iter().map(|id| id.to_string()).collect();
        for x in self.restarts.iter().filter(|x| x.step == step) {
            let mut args = vec![
                "--id".to_string(),
                x.agent.to_string(),
                "--rejoin-at".into(),
                step.to_string(),
            ];
            if !gone.is_empty() {
                args.extend(["--dead".to_string(), gone.join(",")]);
            }
            args.extend(self.respawn.common.iter().cloned());
            args.extend((self.respawn.place)(x.agent as usize + 1));
            let name = format!("agent-{}", x.agent);
            let log = format!("agent-{}.restart-{step}", x.agent);
            let r = &self.respawn;
            procs.push(spawn(&name, &log, &r.bin, &args, &r.logs, Stdout::Log)?);
            tracing::info!(agent = x.agent, step, "restarted");
        }
        if let Some(pause) = self.pause {
            pause.go(step);
        }
        Ok(())
    }

    /// Reaps every child that has exited: an agent's error exit is logged (the first few with
    /// their reason), the coordinator's or the plant's is the run's failure.
    fn reap(&self, procs: &mut [Proc], seen: &mut Seen) -> Result<(), Failure> {
        let stopping = self.interrupted.load(Ordering::SeqCst);
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            let Some(st) = p.reap(false).run_context(|| format!("reaping {}", p.name))? else {
                continue;
            };
            if st.success() {
                continue;
            }
            if hosted_ids(&p.name).is_none() {
                if seen.failure.is_none() && !stopping {
                    seen.failure = Some(format!("{} exited with {st}", p.name));
                }
                continue;
            }
            let why = (stopping || seen.agent_errors < SHOWN_AGENT_ERRORS)
                .then(|| last_error_line(&self.respawn.logs, &p.name))
                .flatten();
            // On Ctrl-C every agent stops with "interrupted …", or dies of our SIGTERM if it
            // came before its handler: the request, not news.
            let asked = stopping
                && (std::os::unix::process::ExitStatusExt::signal(&st) == Some(libc::SIGTERM)
                    || why.as_deref().is_some_and(|l| l.contains("interrupted")));
            if !asked {
                // One failure usually takes the others down with it: name the first few with
                // their reason, count the rest.
                seen.agent_errors += 1;
                if seen.agent_errors <= SHOWN_AGENT_ERRORS {
                    let why = why.map(|l| format!(": {l}")).unwrap_or_default();
                    tracing::warn!("{} exited with {st}{why}", p.name);
                }
            }
        }
        Ok(())
    }

    /// After a failure or Ctrl-C: SIGTERM to everybody once, SIGKILL to whoever outlives its
    /// grace (the plant writes the trajectory of the steps flown from its spool before it exits).
    fn stop(&self, procs: &[Proc], seen: &mut Seen) {
        if (seen.failure.is_some() || self.interrupted.load(Ordering::SeqCst)) && seen.stop_since.is_none() {
            seen.stop_since = Some(Instant::now());
            procs.iter().for_each(|p| signal(p, libc::SIGTERM));
        }
        if let Some(t) = seen.stop_since {
            for p in procs {
                let grace = if p.name == "plant" {
                    self.plant_grace
                } else {
                    STOP_GRACE
                };
                if t.elapsed() > grace {
                    signal(p, libc::SIGKILL);
                }
            }
        }
    }

    /// Every child is reaped: clear the bar, count the agent errors not named.
    fn finish(&self, seen: &Seen) {
        if let Some(pb) = self.progress {
            pb.finish_and_clear();
        }
        if seen.agent_errors > SHOWN_AGENT_ERRORS {
            tracing::warn!(
                "… and {} more agent processes exited with an error (see logs/ of the run)",
                seen.agent_errors - SHOWN_AGENT_ERRORS
            );
        }
    }
}

/// What wakes the supervision loop besides its tick.
enum Event {
    /// The coordinator holds the run at a step boundary.
    Paused(dstc_transport::Paused),
    /// The launcher's end of the pauses failed (why).
    PauseFailed(String),
    /// Some child has exited (not reaped yet).
    ChildExited,
}

/// The longest the supervision loop sleeps without an event: it ticks the progress bar and
/// the stop grace, and sees Ctrl-C. Pauses and exits wake it at once. At 2 ms this wake-up
/// alone cost the paper run 8–14 % per step (27.1 → 25.0, 29.9 → 25.8 µs at N = 3, 15
/// interleaved rounds; N = 10 152 → 137): it preempts a spinning process on a busy core.
const SUPERVISE_TICK: Duration = Duration::from_millis(50);

/// A thread that blocks in waitid(2) until some child has exited (without reaping it), sends
/// [`Event::ChildExited`], and waits for the returned channel before it looks again (so the
/// loop reaps first). It ends with the last child, or when the loop is gone.
fn spawn_exit_watch(tx: Sender<Event>) -> Sender<()> {
    let (ack_tx, ack_rx) = std::sync::mpsc::channel::<()>();
    std::thread::spawn(move || {
        let mut last_pid = 0;
        loop {
            // SAFETY: a zeroed siginfo_t is a valid out-parameter; waitid writes at most its size.
            let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
            let rc = unsafe { libc::waitid(libc::P_ALL, 0, &mut info, libc::WEXITED | libc::WNOWAIT) };
            if rc != 0 {
                if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
                    continue;
                }
                break; // ECHILD: no child left
            }
            let pid = unsafe { info.si_pid() };
            if pid == last_pid {
                // Still unreaped after the loop looked (not one of its processes): pace it.
                std::thread::sleep(SUPERVISE_TICK);
            }
            last_pid = pid;
            if tx.send(Event::ChildExited).is_err() || ack_rx.recv().is_err() {
                break;
            }
        }
    });
    ack_tx
}

/// Whether some child of this process has exited and is not reaped yet (it stays unreaped:
/// `WNOWAIT`), or waitid(2) cannot tell.
fn some_child_exited() -> bool {
    // SAFETY: a zeroed siginfo_t is a valid out-parameter; waitid writes at most its size.
    let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::waitid(libc::P_ALL, 0, &mut info, libc::WEXITED | libc::WNOHANG | libc::WNOWAIT) };
    // With WNOHANG and no exited child, si_pid stays 0.
    rc != 0 || unsafe { info.si_pid() } != 0
}

/// Agent processes whose error exit is logged one by one; the rest are counted.
const SHOWN_AGENT_ERRORS: usize = 3;

/// The last `swarm-…` error line of process `name`'s log in the directory `logs`.
pub(crate) fn last_error_line(logs: &Path, name: &str) -> Option<String> {
    let text = std::fs::read_to_string(logs.join(format!("{name}.log"))).ok()?;
    text.lines()
        .rev()
        .find(|l| l.starts_with("swarm-"))
        .map(|l| l.to_string())
}

fn summarize(
    r: &Resolved,
    dir: &Path,
    spawn_unix: f64,
    wall: Instant,
    failure: Option<String>,
    interrupted: bool,
    kills: &KillLog,
) -> Result<Summary, Failure> {
    let n = r.scenario.agents;
    let plant: Option<PlantReport> = report::read_report(&report::plant_report_path(dir)).ok();
    let coord: Option<CoordinatorReport> = report::read_report(&report::coordinator_report_path(dir)).ok();
    let agents: Vec<Option<AgentReport>> = (1..=n as u32)
        .map(|id| report::read_report(&report::agent_report_path(dir, id)).ok())
        .collect();
    let traj = plant.as_ref().map(|p| p.trajectory.clone()).unwrap_or_default();
    // Sent: what each agent counted; an agent killed before it could report is credited with
    // the triggers it reported to the plant in its controls, step by step.
    let telemetry_of = |i: usize| -> u64 { traj.uavs.get(i).map_or(0, |m| m.iter().map(|c| c.triggers).sum()) };
    // An agent with a fault (killed, maybe restarted) has no report of its whole life: the
    // plant's telemetry is its record.
    let faulted = |i: usize| {
        plant
            .as_ref()
            .is_some_and(|p| p.faults.iter().any(|f| f.agent as usize == i + 1))
    };
    let sent: u64 = (0..n)
        .map(|i| match &agents[i] {
            Some(a) if !faulted(i) => a.broadcasts.iter().sum(),
            _ => telemetry_of(i),
        })
        .sum();
    let dropped: u64 = agents.iter().flatten().map(|a| a.dropped).sum();
    let rejected: u64 = agents.iter().flatten().map(|a| a.rejected).sum::<u64>()
        + plant.as_ref().map_or(0, |p| p.rejected)
        + coord.as_ref().map_or(0, |c| c.rejected);
    let timing = match &coord {
        Some(c) if c.step0_unix_s > 0.0 => {
            let loop_s = c.end_unix_s - c.step0_unix_s;
            Timing {
                startup_s: c.step0_unix_s - spawn_unix,
                loop_s,
                us_per_step: if r.steps > 0 {
                    loop_s * 1e6 / r.steps as f64
                } else {
                    0.0
                },
                render_s: traj.render_s,
            }
        }
        _ => Timing::default(),
    };
    let mut summary = compose_summary(
        r,
        &traj,
        sent,
        plant.as_ref().and_then(|p| p.divergence.clone()),
        timing,
        Mode::MultiProcess,
    );
    summary.wall_s = wall.elapsed().as_secs_f64();
    summary.messages.broadcasts_received_by_coordinator = coord.as_ref().map(|c| c.broadcasts_received());
    summary.messages.broadcast_samples = coord.as_ref().map(|c| c.broadcast_samples);
    summary.messages.broadcasts_dropped = Some(dropped);
    summary.messages.rejected = Some(rejected);
    summary.messages.controls = plant.as_ref().map(|p| p.controls_received);
    summary.messages.states = plant.as_ref().map(|p| p.states_sent);
    summary.interrupted = interrupted;
    if let Some(p) = &plant {
        for (u, &a) in summary.uavs.iter_mut().zip(p.alive.iter()) {
            u.alive = a;
        }
        for (nth, f) in p.faults.iter().enumerate() {
            // The n-th fault of an agent matches its n-th kill (an agent can be killed,
            // restarted and killed again).
            let nth_of_agent = p.faults[..nth].iter().filter(|g| g.agent == f.agent).count();
            let killed = kills.killed.iter().filter(|(a, _, _)| *a == f.agent).nth(nth_of_agent);
            let (kind, at_step, since) = match killed {
                Some((_, step, at)) => (FaultKind::Killed, *step, *at),
                None => {
                    let died = kills
                        .died
                        .iter()
                        .find(|(a, _)| *a == f.agent)
                        .map_or(f.detected_unix_s, |d| d.1);
                    (FaultKind::Died, f.detected_at_step, died)
                }
            };
            summary.faults.push(dstc_core::sim::FaultRecord {
                agent: f.agent,
                kind,
                at_step,
                detected_at_step: f.detected_at_step,
                detected_after_ms: ((f.detected_unix_s - since) * 1000.0).max(0.0),
                rejoined_at_step: p
                    .rejoined
                    .iter()
                    .find(|(a, k)| *a == f.agent && *k > f.detected_at_step)
                    .map(|r| r.1),
            });
        }
    }
    if traj.rows == 0 {
        summary.constraints_held = false;
    }
    if interrupted {
        summary.status = Status::Interrupted;
    } else if let Some(f) = failure {
        let detail = f
            .split_whitespace()
            .next()
            .and_then(|name| last_error_line(&dir.join("logs"), name));
        summary.status = Status::Failed;
        summary.failure = Some(match detail {
            Some(d) => format!("{f}: {d}"),
            None => f,
        });
    } else if summary.status == Status::Completed {
        // The counts must agree: sent by the agents (less what was dropped on purpose),
        // received by the coordinator, rows of triggers.csv, and the triggers the agents
        // reported in their telemetry.
        let rows = std::fs::read_to_string(dir.join("triggers.csv"))
            .map(|t| t.lines().count().saturating_sub(1) as u64)
            .unwrap_or(0);
        let telemetry: u64 = (0..n).map(telemetry_of).sum();
        let received = summary.messages.broadcasts_received_by_coordinator.unwrap_or(0);
        let live_reports_agree = (0..n).all(|i| {
            faulted(i)
                || agents[i]
                    .as_ref()
                    .is_none_or(|a| a.broadcasts.iter().sum::<u64>() == telemetry_of(i))
        });
        let clean = summary.faults.is_empty();
        let agree =
            received == rows && live_reports_agree && (!clean || (sent == received + dropped && sent == telemetry));
        if !agree || traj.rows == 0 || (clean && agents.iter().any(|a| a.is_none())) {
            summary.status = Status::Failed;
            summary.failure = Some(format!(
                "message counts disagree: sent {sent}, dropped {dropped}, received by the coordinator {received}, triggers.csv rows {rows}, triggers in telemetry {telemetry}"
            ));
        }
    }
    Ok(summary)
}

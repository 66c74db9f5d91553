//! `swarm run`.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use dstc_core::scenario::{Resolved, Scenario};
use dstc_core::sim::Outcome;
use dstc_rundir::output::Summary;
use dstc_rundir::{Recorder, RunFiles};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::{PlacementArg, RunArgs, TrajectoryWritesArg, WaitArg};
use crate::limits;
use crate::multi;
use crate::outdir;
use crate::{Failure, ResultExt};
use dstc_node as node;

/// The scenario of a run: the file (or the paper default) with the flags applied, validated.
pub fn resolve(a: &RunArgs) -> Result<Resolved, Failure> {
    let mut s = match &a.scenario {
        Some(p) => Scenario::load(p).or_input()?,
        None => Scenario::default(),
    };
    if let Some(m) = &a.mechanism {
        s.mechanism = m.clone();
    }
    if let Some(n) = a.agents {
        s.agents = n;
    }
    if let Some(t) = a.topology {
        s.topology.kind = t;
    }
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    if let Some(t) = a.t_end {
        s.t_end = t;
    }
    if let Some(p) = a.drop {
        s.comm_drop_prob = p;
    }
    if let Some(d) = a.delay {
        s.comm_delay_steps = d;
    }
    s.resolve().or_input()
}

fn progress_bar(a: &RunArgs, steps: u64) -> Option<ProgressBar> {
    if a.quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = ProgressBar::new(steps);
    pb.set_style(
        ProgressStyle::with_template("{spinner} {bar:40} {pos}/{len} steps {elapsed_precise} ({per_sec})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    Some(pb)
}

/// A trajectory above this size gets a note at the start (N = 1000 for 30 s: ≈ 6 GB).
const BIG_TRAJECTORY_BYTES: u64 = 1_000_000_000;

pub fn run(a: &RunArgs) -> Result<(), Failure> {
    let wall = Instant::now();
    let r = resolve(a)?;
    if !(a.realtime.is_finite() && a.realtime >= 0.0) {
        return Err(Failure::input(format!("--realtime must be ≥ 0 (got {})", a.realtime)));
    }
    if a.in_process && a.realtime > 0.0 {
        return Err(Failure::input(
            "--realtime paces the multi-process run; it has no effect with --in-process",
        ));
    }
    if !a.in_process && r.scenario.comm_delay_steps == 0 {
        return Err(Failure::input(
            "comm_delay_steps = 0 needs --in-process (across processes a broadcast is used from the next step)",
        ));
    }
    let (kills, restarts) = parse_faults(a, &r)?;
    let (placement, spin_us) = policy(a, r.scenario.agents)?;
    if a.in_process && (a.spin_us.is_some() || a.placement != PlacementArg::Auto || a.wait != WaitArg::Auto) {
        return Err(Failure::input(
            "--placement, --wait and --spin-us place processes; they have no effect with --in-process",
        ));
    }
    // What the machine must hold for the processes, checked before anything is written.
    let agents_per_process = if a.in_process {
        1
    } else {
        limits::check_memory(r.scenario.agents, 1, limits::available_memory_bytes())?;
        limits::fit_open_files(
            &r.graph,
            agents_per_process(a, r.scenario.agents, !kills.is_empty())?,
            a.agents_per_process.trim() == "auto",
            node::raise_open_files_limit(),
        )?
    };
    let target = a
        .out
        .clone()
        .unwrap_or_else(|| outdir::default_dir(&r.scenario.name, r.scenario.mechanism.name()));
    let staged = outdir::stage(&target)?;
    // Rows k = 0..=steps of every UAV: refuse a run the disk cannot hold, warn of a big one.
    let writes = trajectory_writes(a.trajectory_writes, r.scenario.agents);
    let spooled = !a.in_process && writes == node::TrajectoryWrites::Deferred;
    let traj_bytes = staged.check_space(r.scenario.agents, r.steps + 1, spooled)?;
    if traj_bytes > BIG_TRAJECTORY_BYTES && !a.quiet {
        eprintln!(
            "note: trajectory.csv will be about {} ({} UAVs × {} steps)",
            outdir::human_bytes(traj_bytes),
            r.scenario.agents,
            r.steps + 1
        );
    }
    let files = RunFiles::new(&staged.tmp);
    if !a.in_process {
        let interrupted = Arc::new(AtomicBool::new(false));
        let flag = interrupted.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
        let opt = multi::MultiOptions {
            realtime: a.realtime,
            step_timeout_ms: match a.step_timeout_ms {
                Some(ms) if ms >= 100 => ms,
                Some(ms) => return Err(Failure::input(format!("--step-timeout-ms {ms}: must be at least 100"))),
                None => step_timeout_ms(&r, a.realtime),
            },
            placement,
            spin_us,
            agents_per_process,
            trajectory_writes: writes,
            kills: kills.clone(),
            restarts: restarts.clone(),
        };
        let summary = multi::run(&r, &staged.tmp, &opt, &interrupted, wall, progress_bar(a, r.steps))?;
        write_summary(&files, &summary)?;
        plots(a, &staged.tmp)?;
        let dir = staged.commit()?;
        let outcome = match &summary.divergence {
            Some(d) => Outcome::Diverged(d.clone()),
            None => Outcome::Completed,
        };
        if summary.interrupted {
            return Err(Failure::interrupted(format!(
                "interrupted; partial results in {}",
                dir.display()
            )));
        }
        if let Some(f) = &summary.failure {
            return Err(Failure::run(format!("run failed: {f}; see {}", dir.display())));
        }
        return report(a, &summary, &dir, &outcome);
    }
    let mut rec = Recorder::create(&files, &r)?;
    let pb = progress_bar(a, r.steps);
    let res = dstc_protocol::run_with_faults(&r, &kills, &restarts, &mut rec, |k| {
        if let Some(pb) = &pb {
            pb.set_position(k);
        }
    })?;
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    let summary = dstc_rundir::summarize(&r, rec, &res, wall.elapsed().as_secs_f64())?;
    let outcome = res.outcome;
    write_summary(&files, &summary)?;
    std::fs::write(staged.tmp.join("scenario.toml"), r.scenario.to_toml().or_run()?)?;
    plots(a, &staged.tmp)?;
    let dir = staged.commit()?;
    report(a, &summary, &dir, &outcome)
}

/// `--plots`: figures rendered into the staged directory, so a failure leaves no run directory.
fn plots(a: &RunArgs, dir: &std::path::Path) -> Result<(), Failure> {
    if a.plots {
        crate::figures::render_run(dir, &dir.join("figures"))?;
    }
    Ok(())
}

/// `ID@T` → the agent and the step boundary `round(T / dt)`; the agent must exist and T lie
/// inside the run.
fn parse_at(flag: &str, spec: &str, r: &Resolved) -> Result<(u32, u64), Failure> {
    let s = &r.scenario;
    let bad = |why: String| Failure::input(format!("--{flag} {spec}: {why}"));
    let (id, t) = spec
        .split_once('@')
        .ok_or_else(|| bad("expected ID@T, e.g. 2@12".into()))?;
    let id: u32 = id.trim().parse().map_err(|_| bad(format!("'{id}' is not a UAV id")))?;
    let t: f64 = t
        .trim()
        .parse()
        .map_err(|_| bad(format!("'{t}' is not a time in seconds")))?;
    if id < 1 || id as usize > s.agents {
        return Err(bad(format!("there is no agent {id} (agents are 1..={})", s.agents)));
    }
    let step = (t / s.dt).round();
    if !(t.is_finite() && t >= 0.0 && t < s.t_end && (step as u64) < r.steps) {
        return Err(bad(format!("time {t} s is outside the run [0, {}) s", s.t_end)));
    }
    Ok((id, step as u64))
}

/// `--kill` and `--restart` specs → the fault plan. Per agent the events must alternate
/// kill, restart, kill, …; a restart comes at least `delay + 2` steps after its kill (the
/// death is announced one boundary after the kill, and no broadcast of the dead agent may
/// still be on its way), a new kill at least one step after the restart.
fn parse_faults(
    a: &RunArgs,
    r: &Resolved,
) -> Result<(Vec<dstc_core::sim::Kill>, Vec<dstc_core::sim::Restart>), Failure> {
    let mut kills = Vec::new();
    let mut restarts = Vec::new();
    for spec in &a.kill {
        let (agent, step) = parse_at("kill", spec, r)?;
        kills.push(dstc_core::sim::Kill { agent, step });
    }
    for spec in &a.restart {
        let (agent, step) = parse_at("restart", spec, r)?;
        restarts.push(dstc_core::sim::Restart { agent, step });
    }
    let gap = r.scenario.comm_delay_steps + 2;
    for id in 1..=r.scenario.agents as u32 {
        // (step, is_restart) in time order.
        let mut ev: Vec<(u64, bool)> = kills
            .iter()
            .filter(|k| k.agent == id)
            .map(|k| (k.step, false))
            .chain(restarts.iter().filter(|x| x.agent == id).map(|x| (x.step, true)))
            .collect();
        ev.sort_unstable();
        let dt = r.scenario.dt;
        for (i, &(k, restart)) in ev.iter().enumerate() {
            let prev = i.checked_sub(1).map(|p| ev[p]);
            match (restart, prev) {
                (false, None) | (true, Some((_, false))) | (false, Some((_, true))) => {}
                (true, _) => {
                    return Err(Failure::input(format!(
                        "--restart {id}@{}: agent {id} is not killed before then (add --kill {id}@T earlier)",
                        k as f64 * dt
                    )))
                }
                (false, Some(_)) => {
                    return Err(Failure::input(format!(
                        "--kill {id}@{}: agent {id} is already dead then (restart it in between with --restart)",
                        k as f64 * dt
                    )))
                }
            }
            if let Some((p, _)) = prev {
                let need = if restart { gap } else { 1 };
                if k < p + need {
                    return Err(Failure::input(format!(
                        "--{} {id}@{}: must come at least {need} step(s) ({:.3} s) after the {} at {} s",
                        if restart { "restart" } else { "kill" },
                        k as f64 * dt,
                        need as f64 * dt,
                        if restart { "kill" } else { "restart" },
                        p as f64 * dt
                    )));
                }
            }
        }
    }
    Ok((kills, restarts))
}

/// Deadline of a wait inside the step loop: 2 s, or 20 paced steps if that is longer.
fn step_timeout_ms(r: &Resolved, realtime: f64) -> u64 {
    let paced = if realtime > 0.0 {
        20.0 * r.scenario.dt / realtime * 1000.0
    } else {
        0.0
    };
    (paced.ceil() as u64).max(2000)
}

/// The placement and waiting policy of this run (`auto` resolved by N and the CPUs this
/// process may use).
fn policy(a: &RunArgs, agents: usize) -> Result<(node::Placement, u64), Failure> {
    let cpus = node::allowed_cpus().map(|c| c.len()).unwrap_or(1);
    resolve_policy(a.placement, a.wait, a.spin_us, agents, cpus).map_err(Failure::input)
}

/// `--trajectory-writes`, `auto` resolved by N and the CPUs this process may use.
pub(crate) fn trajectory_writes(w: TrajectoryWritesArg, uavs: usize) -> node::TrajectoryWrites {
    match w {
        TrajectoryWritesArg::Inline => node::TrajectoryWrites::Inline,
        TrajectoryWritesArg::Deferred => node::TrajectoryWrites::Deferred,
        TrajectoryWritesArg::Auto => {
            let cpus = node::allowed_cpus().map(|c| c.len()).unwrap_or(1);
            node::TrajectoryWrites::auto(uavs, cpus)
        }
    }
}

/// The placement and the poll budget (µs) of `--placement P --wait W --spin-us S` for `n` UAVs
/// on `cpus` CPUs, `auto` resolved; `swarm bench` resolves its flags with the same rule. `auto`
/// follows the measurements in docs/BENCHMARKS.md: with two or more CPUs, processes spread
/// over the CPUs and poll with `sched_yield` for [`auto_spin_us`] before blocking (at N = 3,
/// 43 µs per step against 148 µs unpinned and blocking); with one CPU, everything shares it
/// and blocks at once.
pub(crate) fn resolve_policy(
    p: PlacementArg,
    w: WaitArg,
    spin_us: Option<u64>,
    n: usize,
    cpus: usize,
) -> Result<(node::Placement, u64), String> {
    let placement = match p {
        PlacementArg::None => node::Placement::None,
        PlacementArg::OneCore => node::Placement::OneCore,
        PlacementArg::Spread => node::Placement::Spread,
        PlacementArg::Auto if cpus < 2 => node::Placement::OneCore,
        PlacementArg::Auto => node::Placement::Spread,
    };
    if let Some(us) = spin_us {
        if w == WaitArg::Block {
            return Err(format!("--spin-us {us}: --wait block never polls (use --wait spin)"));
        }
        if !(1..=MAX_SPIN_US).contains(&us) {
            return Err(format!(
                "--spin-us {us}: must be in 1..={MAX_SPIN_US} (use --wait block to block at once)"
            ));
        }
        return Ok((placement, us));
    }
    let spin_us = match w {
        WaitArg::Block => 0,
        WaitArg::Spin => auto_spin_us(n, cpus.max(2)),
        WaitArg::Auto => auto_spin_us(n, cpus),
    };
    Ok((placement, spin_us))
}

/// The poll budget `auto` chooses for `n` UAVs on `cpus` CPUs (µs; 0 = block at once): with
/// up to [`FEW_UAVS_PER_CPU`] UAVs per CPU a step is short (≈ 25–200 µs), so a waiting process
/// polls for [`SPIN_US_FEW`] and rarely pays a block and a wake-up; with more, it polls
/// [`SPIN_US_MANY`]. From the spin sweeps of docs/BENCHMARKS.md: 100 µs beat 30 µs at N = 3 and
/// 10 in all three sweeps; since the futex trigger made a poll a few atomics instead of two
/// system calls, 300 µs beat 30 µs at N = 30 and 100 in all five comparisons.
pub(crate) fn auto_spin_us(n: usize, cpus: usize) -> u64 {
    if cpus < 2 {
        0
    } else if n <= FEW_UAVS_PER_CPU * cpus {
        SPIN_US_FEW
    } else {
        SPIN_US_MANY
    }
}

/// `auto` polls [`SPIN_US_FEW`] up to this many UAVs per CPU.
pub(crate) const FEW_UAVS_PER_CPU: usize = 5;
/// Poll budgets of `auto` and `--wait spin` (µs), by UAVs per CPU.
pub(crate) const SPIN_US_FEW: u64 = 100;
pub(crate) const SPIN_US_MANY: u64 = 300;

/// The longest `--spin-us`: past it a wait burns a core for a step that is not coming.
pub(crate) const MAX_SPIN_US: u64 = 100_000;

/// `--agents-per-process`: a number in 1..=N, or auto — one process per agent up to
/// [`AUTO_GROUP_ABOVE`] UAVs (and whenever agents are killed: a kill targets one process), else
/// about two agent processes per CPU (docs/BENCHMARKS.md). Killing or restarting one agent
/// needs one agent per process.
fn agents_per_process(a: &RunArgs, n: usize, faults: bool) -> Result<usize, Failure> {
    let spec = a.agents_per_process.trim();
    if spec == "auto" {
        return Ok(if faults { 1 } else { auto_agents_per_process(n) });
    }
    let k: usize = spec
        .parse()
        .map_err(|_| Failure::input(format!("--agents-per-process {spec}: expected a number or auto")))?;
    if k == 0 || k > n {
        return Err(Failure::input(format!(
            "--agents-per-process {k}: must be in 1..={n} (the number of UAVs)"
        )));
    }
    if k > 1 && faults {
        return Err(Failure::input(format!(
            "--agents-per-process {k}: --kill and --restart need one agent per process (use 1)"
        )));
    }
    Ok(k)
}

/// What `--agents-per-process auto` starts from without faults: one agent per process up to
/// [`AUTO_GROUP_ABOVE`] UAVs, else about two agent processes per CPU (before the open-files
/// fit of [`limits::fit_open_files`]).
pub(crate) fn auto_agents_per_process(n: usize) -> usize {
    if n <= AUTO_GROUP_ABOVE {
        return 1;
    }
    let cpus = node::allowed_cpus().map(|c| c.len()).unwrap_or(1).max(1);
    n.div_ceil(2 * cpus)
}

/// `--agents-per-process auto` hosts one agent per process up to this many UAVs.
const AUTO_GROUP_ABOVE: usize = 128;

fn write_summary(files: &RunFiles, s: &Summary) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(s).map_err(|e| Failure::run(format!("cannot encode summary: {e}")))?;
    std::fs::write(files.summary(), text + "\n")?;
    Ok(())
}

fn report(a: &RunArgs, s: &Summary, dir: &std::path::Path, outcome: &Outcome) -> Result<(), Failure> {
    if let Outcome::Diverged(d) = outcome {
        return Err(Failure::run(format!(
            "diverged: UAV {} {} at t = {:.3} s (step {}): {}; results up to it in {}",
            d.uav,
            d.channel,
            d.t,
            d.step,
            d.reason,
            dir.display()
        )));
    }
    if !a.quiet {
        // Mean RMSE over the UAVs whose agent lived to the end (m/s, deg): what `--drop`,
        // `--delay` or a kill did to accuracy.
        let live: Vec<_> = s.uavs.iter().filter(|u| u.alive).collect();
        if !live.is_empty() {
            let mean = |c: usize| live.iter().map(|u| u.channels.get(c).rmse).sum::<f64>() / live.len() as f64;
            println!(
                "RMSE (mean of {} live UAVs): velocity {:.4} m/s, roll {:.4}°, pitch {:.4}°, yaw {:.4}°",
                live.len(),
                mean(0),
                mean(1),
                mean(2),
                mean(3)
            );
        }
        println!(
            "{}: {} UAVs, {} steps, {} broadcasts ({:.2}% fewer than periodic){}{}, constraints {}, {:.3} s → {}",
            s.status,
            s.agents,
            s.steps,
            s.messages.broadcasts_sent,
            s.messages.reduction_pct,
            match s.messages.broadcasts_dropped {
                Some(d) if d > 0 => format!(", {d} lost at the sender"),
                _ => String::new(),
            },
            if s.faults.is_empty() {
                String::new()
            } else {
                format!(", {} agent fault(s)", s.faults.len())
            },
            if s.constraints_held { "held" } else { "VIOLATED" },
            s.wall_s,
            dir.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod policy_tests {
    use super::*;

    fn resolve(w: WaitArg, spin: Option<u64>, n: usize, cpus: usize) -> Result<u64, String> {
        resolve_policy(PlacementArg::Auto, w, spin, n, cpus).map(|(_, us)| us)
    }

    #[test]
    fn auto_spins_longer_with_few_uavs_per_cpu_and_blocks_on_one_cpu() {
        assert_eq!(resolve(WaitArg::Auto, None, 3, 2), Ok(SPIN_US_FEW));
        assert_eq!(resolve(WaitArg::Auto, None, 10, 2), Ok(SPIN_US_FEW));
        assert_eq!(resolve(WaitArg::Auto, None, 11, 2), Ok(SPIN_US_MANY));
        assert_eq!(resolve(WaitArg::Auto, None, 100, 2), Ok(SPIN_US_MANY));
        assert_eq!(resolve(WaitArg::Auto, None, 20, 4), Ok(SPIN_US_FEW));
        assert_eq!(resolve(WaitArg::Auto, None, 3, 1), Ok(0));
        assert_eq!(resolve(WaitArg::Spin, None, 3, 1), Ok(SPIN_US_FEW));
        assert_eq!(resolve(WaitArg::Block, None, 3, 2), Ok(0));
        assert_eq!(
            resolve_policy(PlacementArg::Auto, WaitArg::Auto, None, 3, 1).map(|(p, _)| p),
            Ok(node::Placement::OneCore)
        );
    }

    #[test]
    fn an_explicit_budget_wins_and_is_checked() {
        assert_eq!(resolve(WaitArg::Auto, Some(250), 100, 2), Ok(250));
        assert_eq!(resolve(WaitArg::Spin, Some(7), 3, 1), Ok(7));
        assert!(resolve(WaitArg::Block, Some(7), 3, 2)
            .unwrap_err()
            .contains("--wait block"));
        assert!(resolve(WaitArg::Spin, Some(0), 3, 2).is_err());
        assert!(resolve(WaitArg::Spin, Some(MAX_SPIN_US + 1), 3, 2).is_err());
    }
}

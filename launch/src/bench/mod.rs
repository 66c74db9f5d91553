//! `swarm bench`: µs per step of the same scenario in-process (compute only), across
//! processes (`swarm run`) and on the IPC floor (`floor`: the same processes, launched the
//! same way, running their roles' null work — the same hops, messages and broadcast services
//! at the same broadcast rate, no physics) — on our transport, and on iceoryx2's stock service
//! for reference — for several N, side by side on one machine; with `--policy-sweep` under
//! every placement × wait policy. Writes bench.json, bench.csv and bench-steps.svg/png into
//! `--out`.

mod child;
mod floor;
mod measure;
mod plot;
mod report;
mod stats;
mod switch;

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

use clap::{Args, ValueEnum};
use dstc_node::FlavorArg;
use serde::Serialize;

use crate::policy::{self, Policy};
use crate::policy::{PlacementArg, WaitArg};
use crate::Failure;
use measure::{Case, Sample};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Swarm sizes N to measure, comma-separated.
    #[arg(long, value_name = "N,…", value_delimiter = ',', default_value = "3,10,30,100")]
    pub agents: Vec<usize>,
    /// Simulated seconds per run (default 30, the paper's horizon; 1 with --quick).
    #[arg(long, value_name = "SECS", allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Runs per measurement; tables show the median (default: at least 3, and as many more,
    /// up to 15, as fit 6 s of wall time per measurement — short runs are noisy and cheap;
    /// 1 with --quick).
    #[arg(long, value_name = "K")]
    pub repeat: Option<usize>,
    /// Directory for bench.json, bench.csv and bench-steps.{svg,png} (must not exist, or be
    /// empty). Default: runs/bench-<UTC timestamp>/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Short runs, one repeat: checks that everything works, measures little.
    #[arg(long)]
    pub quick: bool,
    /// Modes to measure, comma-separated: in-process, multi-process, floor (the IPC floor on
    /// the transport of `swarm run`), floor-socket (the same loop on iceoryx2's stock service,
    /// whose events travel over a Unix socket: a reference, main policy only).
    #[arg(
        long,
        value_name = "M,…",
        value_delimiter = ',',
        default_value = "in-process,multi-process,floor,floor-socket"
    )]
    pub modes: Vec<Mode>,
    /// Placement of the multi-process run and the floor (as `swarm run --placement`).
    #[arg(long, value_name = "P", default_value = "auto")]
    pub placement: PlacementArg,
    /// Waiting of the multi-process run and the floor (as `swarm run --wait`).
    #[arg(long, value_name = "W", default_value = "auto")]
    pub wait: WaitArg,
    /// Poll budget of a spinning wait in µs (as `swarm run --spin-us`; default: chosen by N).
    #[arg(long, value_name = "US")]
    pub spin_us: Option<u64>,
    /// Also measure the multi-process run and the floor under every placement × wait per N.
    #[arg(long)]
    pub policy_sweep: bool,
    /// Also measure the main placement spinning for each of these budgets (µs, comma-separated).
    #[arg(long, value_name = "US,…", value_delimiter = ',')]
    pub spin_sweep: Vec<u64>,
    /// Agents hosted by one agent process, in the multi-process runs and their floors alike (as
    /// `swarm run --agents-per-process K`; at most N of each size). Default 1, the system's
    /// shape: one process per UAV.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub agents_per_process: usize,
    /// Graph: star, line, ring, complete, random (default: the paper's star for N = 3, a ring
    /// otherwise).
    #[arg(long, value_name = "T")]
    pub topology: Option<String>,
    /// Deadline of one run in seconds (default: 60 s plus a generous budget per step and UAV).
    #[arg(long, value_name = "SECS", allow_negative_numbers = true)]
    pub timeout: Option<f64>,
    /// Internal: run one compute-only in-process run and print its timing as JSON.
    #[arg(long, hide = true)]
    pub in_process_child: bool,
    /// Internal: the far end of the machine's wake-up probe (echoes stdin to stdout).
    #[arg(long, hide = true)]
    pub switch_probe_child: bool,
    /// Internal: the CPU of --switch-probe-child.
    #[arg(long, hide = true)]
    pub probe_cpu: Option<usize>,
    /// Internal: run one IPC floor of one N (the run's processes with their null work, in the
    /// --out directory or a temporary one) and print its result as JSON.
    #[arg(long, hide = true)]
    pub floor_run: bool,
    /// Internal, --floor-run: timed steps (default 6000).
    #[arg(long, hide = true)]
    pub steps: Option<u64>,
    /// Internal, --floor-run: untimed steps before them (default 200).
    #[arg(long, hide = true)]
    pub warmup: Option<u64>,
    /// Internal, --floor-run: every agent broadcasts every this many steps, staggered by id (0:
    /// never).
    #[arg(long, hide = true, default_value_t = 0)]
    pub broadcast_every: u64,
    /// Internal, --floor-run: the iceoryx2 service type, futex or socket.
    #[arg(long, hide = true, value_enum, default_value_t = FlavorArg::Futex)]
    pub flavor: FlavorArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    InProcess,
    MultiProcess,
    /// The IPC floor on the transport of `swarm run` (the floor the targets compare with).
    Floor,
    /// The same floor on iceoryx2 0.10's stock `ipc::Service` (`--flavor socket`).
    FloorSocket,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::InProcess => "in-process",
            Mode::MultiProcess => "multi-process",
            Mode::Floor => "floor",
            Mode::FloorSocket => "floor-socket",
        }
    }

    /// What the plot's legend calls it.
    pub fn label(self) -> &'static str {
        match self {
            Mode::FloorSocket => "floor on stock iceoryx2 (socket)",
            m => m.name(),
        }
    }

    /// The transport flavour (`--flavor`) of a floor mode.
    pub fn floor_flavor(self) -> Option<FlavorArg> {
        match self {
            Mode::Floor => Some(FlavorArg::Futex),
            Mode::FloorSocket => Some(FlavorArg::Socket),
            Mode::InProcess | Mode::MultiProcess => None,
        }
    }
}

/// The repeats of one mode at one N under one policy.
#[derive(Clone, Debug, Serialize)]
pub struct Measurement {
    pub mode: Mode,
    pub agents: usize,
    /// Agents per agent process (None in-process).
    pub agents_per_process: Option<usize>,
    /// None in-process (one process, nothing to place).
    pub policy: Option<Policy>,
    /// The policy of `--placement`/`--wait` (the main table), not only a sweep point.
    pub main: bool,
    pub samples: Vec<Sample>,
    /// Runs that failed, with their error line.
    pub failures: Vec<String>,
}

impl Measurement {
    pub fn median_us(&self) -> Option<f64> {
        stats::median(self.samples.iter().map(|s| s.us_per_step))
    }
    pub fn median_of(&self, f: impl Fn(&Sample) -> f64) -> Option<f64> {
        stats::median(self.samples.iter().map(f))
    }
}

/// Everything resolved from the flags.
pub struct Plan {
    pub agents: Vec<usize>,
    pub t_end_s: f64,
    /// `--agents-per-process` (each N hosts at most N per process).
    pub agents_per_process: usize,
    /// Runs per measurement (with `repeat_auto`, the least).
    pub repeat: usize,
    /// More runs where they are short ([`auto_repeats`]).
    pub repeat_auto: bool,
    pub modes: Vec<Mode>,
    /// The policy of the main rows per N (`auto` resolved as `swarm run` resolves it: by N and
    /// the CPUs), in the order of `agents`.
    pub main_policies: Vec<Policy>,
    pub sweep: bool,
    pub spin_sweep: Vec<u64>,
    pub topology: Option<String>,
    pub timeout_s: Option<f64>,
    pub cpus: usize,
    pub dt_s: f64,
}

const MAX_AGENTS: usize = 1000;

fn plan(a: &BenchArgs) -> Result<Plan, Failure> {
    let bad = |m: String| Err(Failure::input(m));
    let mut agents = a.agents.clone();
    agents.sort_unstable();
    agents.dedup();
    if agents.is_empty() || agents.iter().any(|&n| n == 0 || n > MAX_AGENTS) {
        return bad(format!(
            "--agents: every N must be in 1..={MAX_AGENTS} (got {:?})",
            a.agents
        ));
    }
    let t_end_s = a.t_end.unwrap_or(if a.quick { 1.0 } else { 30.0 });
    if !(t_end_s.is_finite() && t_end_s > 0.0) {
        return bad(format!("--t-end must be a positive number of seconds (got {t_end_s})"));
    }
    let repeat = a.repeat.unwrap_or(if a.quick { 1 } else { AUTO_REPEATS_MIN });
    let repeat_auto = a.repeat.is_none() && !a.quick;
    if repeat == 0 {
        return bad("--repeat must be at least 1".into());
    }
    if a.agents_per_process == 0 {
        return bad("--agents-per-process must be at least 1".into());
    }
    if let Some(t) = a.timeout {
        if !(t.is_finite() && t > 0.0) {
            return bad(format!("--timeout must be a positive number of seconds (got {t})"));
        }
    }
    if let Some(t) = &a.topology {
        match t.parse::<dstc_core::scenario::TopologyKind>() {
            Ok(dstc_core::scenario::TopologyKind::Edges | dstc_core::scenario::TopologyKind::Matrix) => {
                return bad(format!("--topology {t}: edges and matrix need a scenario file"));
            }
            Ok(_) => {}
            Err(e) => return bad(format!("--topology: {e}")),
        }
    }
    let mut modes = a.modes.clone();
    modes.sort_unstable();
    modes.dedup();
    if modes.is_empty() {
        return bad("--modes: nothing to measure".into());
    }
    // Every case must resolve (graph connected for that N, horizon ≥ one step) before anything
    // runs for minutes.
    let mut dt_s = 0.005;
    for &n in &agents {
        let topo = a.topology.clone().or_else(|| (n != 3).then(|| "ring".to_string()));
        let r = measure::resolve(n, t_end_s, topo.as_deref())?;
        if r.steps == 0 {
            return bad(format!(
                "--t-end {t_end_s} is shorter than one step ({} s)",
                r.scenario.dt
            ));
        }
        dt_s = r.scenario.dt;
    }
    let cpus = dstc_node::allowed_cpus().map(|c| c.len()).unwrap_or(1);
    let main_policies = agents
        .iter()
        .map(|&n| Policy::from_flags(a.placement, a.wait, a.spin_us, n, cpus))
        .collect::<Result<Vec<_>, _>>()
        .map_err(Failure::input)?;
    let mut spin_sweep = a.spin_sweep.clone();
    spin_sweep.sort_unstable();
    spin_sweep.dedup();
    if let Some(&us) = spin_sweep
        .iter()
        .find(|&&us| !(1..=crate::policy::MAX_SPIN_US).contains(&us))
    {
        return bad(format!(
            "--spin-sweep {us}: every budget must be in 1..={} µs",
            crate::policy::MAX_SPIN_US
        ));
    }
    Ok(Plan {
        agents,
        t_end_s,
        agents_per_process: a.agents_per_process,
        repeat,
        repeat_auto,
        modes,
        main_policies,
        sweep: a.policy_sweep,
        spin_sweep,
        topology: a.topology.clone(),
        timeout_s: a.timeout,
        cpus,
        dt_s,
    })
}

/// The fewest and the most runs per measurement of the default `--repeat`.
const AUTO_REPEATS_MIN: usize = 3;
const AUTO_REPEATS_MAX: usize = 15;
/// The wall time the default `--repeat` spends per measurement, at most (unless 3 runs take
/// longer): at N = 3 a 30 s run is over in ≈ 0.3 s and a median of 3 still moves by ±10 %.
const AUTO_REPEATS_BUDGET_S: f64 = 6.0;

/// Runs per measurement when the slowest run of the first round took `wall_s`.
fn auto_repeats(wall_s: f64) -> usize {
    if !(wall_s.is_finite() && wall_s > 0.0) {
        return AUTO_REPEATS_MIN;
    }
    ((AUTO_REPEATS_BUDGET_S / wall_s).floor() as usize).clamp(AUTO_REPEATS_MIN, AUTO_REPEATS_MAX)
}

/// The rounds of one measurement: `--repeat K`, or by default as many as [`auto_repeats`]
/// gives once the first round's slowest run is known.
struct Rounds<'p> {
    plan: &'p Plan,
    done: usize,
    total: usize,
}

impl<'p> Rounds<'p> {
    fn new(plan: &'p Plan) -> Self {
        Self {
            plan,
            done: 0,
            total: plan.repeat,
        }
    }

    fn more(&self) -> bool {
        self.done < self.total
    }

    /// Ends a round whose slowest run took `slowest_wall_s`.
    fn end(&mut self, slowest_wall_s: f64) {
        if self.done == 0 && self.plan.repeat_auto {
            self.total = auto_repeats(slowest_wall_s);
        }
        self.done += 1;
    }
}

/// The deadline of one run: start-up (60 s covers N = 1000 node creation) plus 50 ms per step
/// and 0.5 ms per step and UAV — 10–30× the slowest policy measured.
fn deadline(p: &Plan, n: usize, steps: u64) -> Duration {
    match p.timeout_s {
        Some(t) => Duration::from_secs_f64(t),
        None => Duration::from_secs_f64(60.0 + steps as f64 * (0.05 + 0.0005 * n as f64)),
    }
}

pub fn run(a: &BenchArgs) -> Result<(), Failure> {
    if a.switch_probe_child {
        return switch::child(a.probe_cpu);
    }
    if a.in_process_child {
        let n = match a.agents.as_slice() {
            [n] => *n,
            _ => return Err(Failure::input("--in-process-child takes exactly one N")),
        };
        return measure::in_process_child(n, a.t_end.unwrap_or(30.0), a.topology.as_deref());
    }
    if a.floor_run {
        return floor::run(a);
    }
    let p = plan(a)?;
    // The binaries are checked before the first minute of measuring, not after: the floors
    // run the multi-process run's.
    if p.modes.iter().any(|m| *m != Mode::InProcess) {
        crate::multi::Bins::find()?;
    }
    let target = a.out.clone().unwrap_or_else(default_dir);
    let staged = crate::outdir::stage(&target)?;
    let scratch = staged.tmp.join("scratch");
    std::fs::create_dir_all(&scratch)?;
    // Ctrl-C: the running child is stopped and reaped (it is in its own process group, so the
    // terminal's SIGINT reaches only us), then we stop.
    let _ = ctrlc::set_handler(|| child::INTERRUPTED.store(true, Ordering::SeqCst));

    let machine = report::Machine::probe(p.cpus);
    eprintln!(
        "swarm bench: N = {:?}, {} s simulated ({} steps), {} run(s) per measurement, on {} ({} CPUs), load {:.2}, wake-up round trip {}",
        p.agents,
        p.t_end_s,
        (p.t_end_s / p.dt_s).round(),
        report::repeat_text(&p),
        machine.cpu_model,
        p.cpus,
        machine.load_start[0],
        report::switch_text(&machine.switch_start),
    );
    let mut results: Vec<Measurement> = Vec::new();
    let mut interrupted = None;
    'outer: for (&n, &main) in p.agents.iter().zip(&p.main_policies) {
        let topo = p.topology.clone();
        let r = measure::resolve(n, p.t_end_s, topo.as_deref().or((n != 3).then_some("ring")))?;
        let case = Case {
            agents: n,
            t_end_s: p.t_end_s,
            topology: topo,
            steps: r.steps,
            deadline: deadline(&p, n, r.steps),
            agents_per_process: p.agents_per_process.min(n),
        };
        if p.modes.contains(&Mode::InProcess) {
            let mut m = Measurement {
                mode: Mode::InProcess,
                agents: n,
                agents_per_process: None,
                policy: None,
                main: true,
                samples: vec![],
                failures: vec![],
            };
            let mut rounds = Rounds::new(&p);
            while rounds.more() {
                if let Err(f) = record(&mut m, measure::in_process(&case)) {
                    interrupted = Some(f);
                    results.push(m);
                    break 'outer;
                }
                rounds.end(m.samples.last().map_or(f64::NAN, |s| s.wall_s));
            }
            results.push(m);
        }
        let mut candidates = vec![main];
        if p.sweep {
            let spin_us = match main.wait {
                policy::Wait::Spin(us) => us,
                policy::Wait::Block => crate::policy::auto_spin_us(n, p.cpus.max(2)),
            };
            candidates.extend(Policy::all(spin_us));
        }
        candidates.extend(p.spin_sweep.iter().map(|&us| main.with_wait(policy::Wait::Spin(us))));
        let mut policies: Vec<Policy> = Vec::new();
        for q in candidates {
            if !policies.contains(&q) {
                policies.push(q);
            }
        }
        // (floor, multi-process, the stock-iceoryx2 floor (main policy only), broadcast rate of
        // the floors) per policy.
        let mut per: Vec<(Measurement, Measurement, Option<Measurement>, u64)> = policies
            .iter()
            .map(|&pol| {
                let floor = Measurement {
                    mode: Mode::Floor,
                    agents: n,
                    agents_per_process: Some(case.agents_per_process),
                    policy: Some(pol),
                    main: pol == main,
                    samples: vec![],
                    failures: vec![],
                };
                let multi = Measurement {
                    mode: Mode::MultiProcess,
                    ..floor.clone()
                };
                let socket = (pol == main && p.modes.contains(&Mode::FloorSocket)).then(|| Measurement {
                    mode: Mode::FloorSocket,
                    ..floor.clone()
                });
                (floor, multi, socket, 0)
            })
            .collect();
        // Interleaved round by round, so a change of load during the measurement hits every
        // policy and both modes alike. The multi-process run goes first: the floor then
        // carries as many broadcasts per step as it really had (none if it is not measured).
        let mut rounds = Rounds::new(&p);
        'rounds: while rounds.more() {
            for (floor, multi, socket, every) in per.iter_mut() {
                let pol = multi.policy.unwrap_or(main);
                if p.modes.contains(&Mode::MultiProcess) {
                    let res = record(multi, measure::multi_process(&case, pol, &scratch));
                    if let Some(s) = multi.samples.last() {
                        *every = measure::broadcast_every(n, case.steps, s.broadcast_samples.unwrap_or(0));
                    }
                    if let Err(f) = res {
                        interrupted = Some(f);
                        break 'rounds;
                    }
                }
                let floors = [
                    Some(&mut *floor).filter(|_| p.modes.contains(&Mode::Floor)),
                    socket.as_mut(),
                ];
                for m in floors.into_iter().flatten() {
                    if let Err(f) = record(m, measure::floor(&case, pol, *every, m.mode, &scratch)) {
                        interrupted = Some(f);
                        break 'rounds;
                    }
                }
            }
            let slowest = per
                .iter()
                .flat_map(|(f, m, so, _)| {
                    f.samples
                        .iter()
                        .chain(&m.samples)
                        .chain(so.iter().flat_map(|x| &x.samples))
                })
                .map(|s| s.wall_s)
                .fold(f64::NAN, f64::max);
            rounds.end(slowest);
        }
        for (floor, multi, socket, _) in per {
            for m in [Some(floor), Some(multi), socket].into_iter().flatten() {
                if !m.samples.is_empty() || !m.failures.is_empty() {
                    results.push(m);
                }
            }
        }
        if interrupted.is_some() {
            break 'outer;
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let machine = machine.finish();
    let rep = report::Report::new(&p, machine, results);
    let text = rep.table();
    print!("{text}");
    rep.write(&staged.tmp)?;
    plot::render(&rep, &staged.tmp)?;
    let dir = staged.commit()?;
    println!("results in {}", dir.display());
    if let Some(f) = interrupted {
        return Err(f);
    }
    let failed: usize = rep.measurements.iter().map(|m| m.failures.len()).sum();
    if failed > 0 {
        return Err(Failure::run(format!(
            "{failed} run(s) failed; see failures in {}",
            dir.join("bench.json").display()
        )));
    }
    Ok(())
}

/// Adds a run's result to `m` and logs it; a failed run is recorded and the bench goes on, an
/// interruption stops it (returned as the error).
fn record(m: &mut Measurement, r: Result<Sample, Failure>) -> Result<(), Failure> {
    let policy = m.policy.map(|p| p.label()).unwrap_or_else(|| "-".into());
    match r {
        Ok(s) => {
            // Too short a run for /proc/stat to tell (NaN): say so, not "NaN".
            let others = if s.other_cores.is_finite() {
                format!("{:.2} cores", s.other_cores)
            } else {
                "- (run too short to tell)".into()
            };
            eprintln!(
                "  {:<13} N = {:<4} {:<18} {:>10.1} µs/step  load {:.1}, other processes {others}",
                m.mode.name(),
                m.agents,
                policy,
                s.us_per_step,
                s.load1,
            );
            m.samples.push(s);
            Ok(())
        }
        Err(f) if f.is_interrupted() => Err(f),
        Err(f) => {
            let e = f.to_string();
            eprintln!("  {:<13} N = {:<4} {:<18} FAILED: {e}", m.mode.name(), m.agents, policy);
            m.failures.push(e);
            Ok(())
        }
    }
}

/// `runs/bench-<UTC timestamp>`.
fn default_dir() -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace([':', '-'], "")
        .replace('T', "-");
    PathBuf::from("runs").join(format!("bench-{}", stamp.trim_end_matches('Z')))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_runs_get_more_repeats_within_bounds() {
        assert_eq!(auto_repeats(0.2), AUTO_REPEATS_MAX);
        assert_eq!(auto_repeats(1.0), 6);
        assert_eq!(auto_repeats(2.5), AUTO_REPEATS_MIN);
        assert_eq!(auto_repeats(60.0), AUTO_REPEATS_MIN);
        assert_eq!(auto_repeats(f64::NAN), AUTO_REPEATS_MIN);
        assert_eq!(auto_repeats(0.0), AUTO_REPEATS_MIN);
    }
}

//! The bench's results: the machine, one row per mode × N × policy with medians, the ratio to
//! the floor, the linear fits, the targets, the policy sweep; as a text table, bench.json and
//! bench.csv.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::stats::{self, LinearFit};
use super::{Measurement, Mode, Plan};
use crate::policy::Policy;
use crate::Failure;

/// Where the numbers were measured.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// CPUs this process may run on (sched_getaffinity).
    pub cpus: usize,
    pub cpu_model: String,
    pub kernel: String,
    /// `/proc/loadavg` 1, 5 and 15 min at the start and at the end.
    pub load_start: [f64; 3],
    pub load_end: [f64; 3],
    pub started_unix_s: f64,
    pub finished_unix_s: f64,
    /// µs per process-to-process round trip over pipes, at the start and at the end: the
    /// machine's wake-up cost, which every step pays many times.
    pub switch_start: super::switch::SwitchCost,
    pub switch_end: Option<super::switch::SwitchCost>,
}

/// `3` or `3–15 (more where runs are short)`.
pub fn repeat_text(p: &Plan) -> String {
    if p.repeat_auto {
        format!(
            "{}–{} (as many as fit {} s)",
            super::AUTO_REPEATS_MIN,
            super::AUTO_REPEATS_MAX,
            super::AUTO_REPEATS_BUDGET_S
        )
    } else {
        p.repeat.to_string()
    }
}

/// `11.6 µs on one CPU, 17.2 µs across two`.
pub fn switch_text(c: &super::switch::SwitchCost) -> String {
    let us = |v: f64| {
        if v.is_finite() {
            format!("{v:.1} µs")
        } else {
            "-".into()
        }
    };
    match c.across_cpus_us {
        Some(x) => format!("{} on one CPU, {} across two", us(c.same_cpu_us), us(x)),
        None => format!("{} on one CPU", us(c.same_cpu_us)),
    }
}

fn allowed() -> Vec<usize> {
    dstc_node::allowed_cpus().unwrap_or_default()
}

fn loadavg() -> [f64; 3] {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = text.split_whitespace().map(|x| x.parse::<f64>().unwrap_or(f64::NAN));
    [(); 3].map(|_| v.next().unwrap_or(f64::NAN))
}

impl Machine {
    pub fn probe(cpus: usize) -> Self {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, m)| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown CPU".into());
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|k| k.trim().to_string())
            .unwrap_or_else(|_| "unknown".into());
        Self {
            cpus,
            cpu_model,
            kernel,
            load_start: loadavg(),
            load_end: [f64::NAN; 3],
            started_unix_s: dstc_node::unix_s(),
            finished_unix_s: 0.0,
            switch_start: super::switch::probe(&allowed()),
            switch_end: None,
        }
    }

    pub fn finish(mut self) -> Self {
        self.load_end = loadavg();
        self.finished_unix_s = dstc_node::unix_s();
        self.switch_end = Some(super::switch::probe(&allowed()));
        self
    }
}

/// One line of the tables: a measurement's medians.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub mode: Mode,
    pub agents: usize,
    /// Agents per agent process (None in-process).
    pub agents_per_process: Option<usize>,
    pub placement: Option<&'static str>,
    pub wait: Option<&'static str>,
    /// The poll budget of a spinning wait (µs).
    pub spin_us: Option<u64>,
    #[serde(skip)]
    pub policy: Option<Policy>,
    /// Multi-process: when its plant formatted `trajectory.csv` (`swarm run`'s default
    /// `--trajectory-writes auto` for this N on these CPUs: "inline" or "deferred").
    pub trajectory: Option<&'static str>,
    pub main: bool,
    pub runs: usize,
    pub failed: usize,
    pub us_per_step: Option<f64>,
    pub us_per_step_min: Option<f64>,
    pub us_per_step_max: Option<f64>,
    /// dt / step time: how many times faster than real time.
    pub realtime_factor: Option<f64>,
    pub cores: Option<f64>,
    /// CPU time of all the run's processes per step (µs).
    pub cpu_us_per_step: Option<f64>,
    pub max_rss_kib: Option<f64>,
    pub agent_rss_mean_kib: Option<f64>,
    pub agent_rss_max_kib: Option<f64>,
    pub plant_rss_kib: Option<f64>,
    pub coordinator_rss_kib: Option<f64>,
    /// CPU µs per step of all agents / the plant / the coordinator / the launcher (multi-process).
    pub agents_cpu_us_per_step: Option<f64>,
    pub plant_cpu_us_per_step: Option<f64>,
    pub coordinator_cpu_us_per_step: Option<f64>,
    pub launcher_cpu_us_per_step: Option<f64>,
    pub p50_us: Option<f64>,
    pub p99_us: Option<f64>,
    /// µs per step over the floor's with the same N and policy (in-process: the main floor;
    /// floor-socket: how much slower iceoryx2's stock service makes the same loop).
    pub floor_ratio: Option<f64>,
    /// Multi-process, main policy: µs per step over the stock-iceoryx2 floor's (floor-socket)
    /// at the same N.
    pub socket_floor_ratio: Option<f64>,
    pub load1_mean: f64,
    /// Cores other processes kept busy during these runs (mean): the noise.
    pub other_cores_mean: f64,
}

/// One mode's `µs = a + b·N` over the main rows.
#[derive(Clone, Debug, Serialize)]
pub struct ModeFit {
    pub mode: Mode,
    pub fit: LinearFit,
    /// Growth exponent between the two largest N (1 = linear).
    pub tail_exponent: Option<f64>,
}

/// The fit of (multi-process − floor) µs per step against N.
#[derive(Clone, Debug, Serialize)]
pub struct OverFloor {
    pub fit: LinearFit,
    /// Growth exponent between the two largest N (1 = linear).
    pub tail_exponent: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Target {
    pub what: String,
    pub measured: Option<f64>,
    pub limit: f64,
    pub unit: &'static str,
    /// None: not measured in this invocation.
    pub met: Option<bool>,
}

/// The fastest multi-process policy at one N of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct Best {
    pub agents: usize,
    pub policy: Policy,
    pub us_per_step: f64,
    /// How much slower the main policy is (1 = it is the best).
    pub main_over_best: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub machine: Machine,
    pub t_end_s: f64,
    pub dt_s: f64,
    /// `--agents-per-process` of the multi-process runs and floors (at most N of each size).
    pub agents_per_process: usize,
    /// Runs per measurement: `3`, or `3–15 (as many as fit 6 s)`.
    pub repeat: String,
    pub topology: String,
    pub rows: Vec<Row>,
    pub fits: Vec<ModeFit>,
    /// What the multi-process run adds to the floor at each N (main policy), fitted the same
    /// way: the growth of our own work, apart from the IPC floor's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub over_floor: Option<OverFloor>,
    pub targets: Vec<Target>,
    /// `--policy-sweep`: the fastest policy per N.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub best: Vec<Best>,
    pub measurements: Vec<Measurement>,
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn row(m: &Measurement, dt_s: f64) -> Row {
    let us = m.median_us();
    let per_step = |f: fn(&super::measure::ProcStats) -> f64| {
        m.median_of(|s| {
            s.procs
                .as_ref()
                .map_or(f64::NAN, |p| f(p) * 1e6 / s.steps.max(1) as f64)
        })
    };
    let proc_kib = |f: fn(&super::measure::ProcStats) -> f64| m.median_of(|s| s.procs.as_ref().map_or(f64::NAN, f));
    Row {
        mode: m.mode,
        agents: m.agents,
        agents_per_process: m.agents_per_process,
        placement: m.policy.map(Policy::placement_name),
        wait: m.policy.map(Policy::wait_name),
        spin_us: m.policy.map(Policy::spin_us).filter(|&us| us > 0),
        policy: m.policy,
        trajectory: (m.mode == Mode::MultiProcess)
            .then(|| crate::policy::trajectory_writes(crate::policy::TrajectoryWritesArg::Auto, m.agents).name()),
        main: m.main,
        runs: m.samples.len(),
        failed: m.failures.len(),
        us_per_step: us,
        us_per_step_min: m.samples.iter().map(|s| s.us_per_step).reduce(f64::min),
        us_per_step_max: m.samples.iter().map(|s| s.us_per_step).reduce(f64::max),
        realtime_factor: us.map(|u| dt_s * 1e6 / u),
        cores: m.median_of(|s| s.cores),
        cpu_us_per_step: m.median_of(|s| s.cpu_us_per_step),
        max_rss_kib: m.median_of(|s| s.max_rss_kib as f64),
        agent_rss_mean_kib: proc_kib(|p| p.agent_rss_mean_kib),
        agent_rss_max_kib: proc_kib(|p| p.agent_rss_max_kib as f64),
        plant_rss_kib: proc_kib(|p| p.plant_rss_kib as f64),
        coordinator_rss_kib: proc_kib(|p| p.coordinator_rss_kib as f64),
        agents_cpu_us_per_step: per_step(|p| p.agents_cpu_s),
        plant_cpu_us_per_step: per_step(|p| p.plant_cpu_s),
        coordinator_cpu_us_per_step: per_step(|p| p.coordinator_cpu_s),
        launcher_cpu_us_per_step: per_step(|p| p.launcher_cpu_s),
        p50_us: m.median_of(|s| s.p50_us.unwrap_or(f64::NAN)),
        p99_us: m.median_of(|s| s.p99_us.unwrap_or(f64::NAN)),
        floor_ratio: None,
        socket_floor_ratio: None,
        load1_mean: mean(m.samples.iter().map(|s| s.load1)),
        other_cores_mean: mean(m.samples.iter().map(|s| s.other_cores)),
    }
}

impl Report {
    pub fn new(p: &Plan, machine: Machine, measurements: Vec<Measurement>) -> Self {
        let mut rows: Vec<Row> = measurements.iter().map(|m| row(m, p.dt_s)).collect();
        let floor_of = |rows: &[Row], n: usize, pol: Option<Policy>, main: bool| {
            rows.iter()
                .find(|r| r.mode == Mode::Floor && r.agents == n && if main { r.main } else { r.policy == pol })
                .and_then(|r| r.us_per_step)
        };
        let socket_floor_of = |rows: &[Row], n: usize| {
            rows.iter()
                .find(|r| r.mode == Mode::FloorSocket && r.agents == n && r.main)
                .and_then(|r| r.us_per_step)
        };
        for i in 0..rows.len() {
            let r = &rows[i];
            let (f, socket) = match r.mode {
                Mode::Floor => (None, None),
                Mode::FloorSocket => (floor_of(&rows, r.agents, r.policy, false), None),
                Mode::InProcess => (floor_of(&rows, r.agents, None, true), None),
                Mode::MultiProcess => (
                    floor_of(&rows, r.agents, r.policy, false),
                    socket_floor_of(&rows, r.agents).filter(|_| r.main),
                ),
            };
            let u = r.us_per_step;
            rows[i].floor_ratio = f.zip(u).map(|(f, u)| u / f);
            rows[i].socket_floor_ratio = socket.zip(u).map(|(f, u)| u / f);
        }
        let fits = [Mode::InProcess, Mode::MultiProcess, Mode::Floor, Mode::FloorSocket]
            .into_iter()
            .filter_map(|mode| {
                let pts: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.mode == mode && r.main)
                    .filter_map(|r| r.us_per_step.map(|u| (r.agents as f64, u)))
                    .collect();
                LinearFit::of(&pts).map(|fit| ModeFit {
                    mode,
                    fit,
                    tail_exponent: stats::tail_exponent(&pts),
                })
            })
            .collect::<Vec<_>>();
        let over: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.mode == Mode::MultiProcess && r.main)
            .filter_map(|r| {
                let f = floor_of(&rows, r.agents, r.policy, false)?;
                Some((r.agents as f64, r.us_per_step? - f))
            })
            .collect();
        let over_floor = LinearFit::of(&over).map(|fit| OverFloor {
            fit,
            tail_exponent: stats::tail_exponent(&over),
        });
        let best = best_policies(&rows);
        let targets = targets(&rows, &fits, p);
        Self {
            machine,
            t_end_s: p.t_end_s,
            dt_s: p.dt_s,
            agents_per_process: p.agents_per_process,
            repeat: repeat_text(p),
            topology: p
                .topology
                .clone()
                .unwrap_or_else(|| "star (the paper's) for N = 3, ring otherwise".into()),
            rows,
            fits,
            over_floor,
            targets,
            best,
            measurements,
        }
    }

    /// `, K agents per process` when the runs were grouped (empty for one per process).
    pub fn shape_text(&self) -> String {
        shape_text(self.agents_per_process)
    }

    pub fn main_rows(&self) -> impl Iterator<Item = &Row> {
        self.rows.iter().filter(|r| r.main)
    }

    /// The tables printed at the end.
    pub fn table(&self) -> String {
        let mut t = String::new();
        let m = &self.machine;
        let _ = writeln!(
            t,
            "\n{} CPUs ({}), kernel {}; load {:.2} → {:.2}; {} s simulated, dt = {} ms, median of {}\n\
             wake-up round trip between two processes: {} at the start; {} at the end\n\
             (cores: CPU time of the run's processes / its wall time; others: cores other processes kept busy meanwhile;\n\
             floor: the same hops and broadcast services, as many broadcasts per step as the multi-process run had;\n\
             floor-socket: that loop on iceoryx2's stock service, whose events go through a Unix socket — a reference, not the targets' floor){}",
            m.cpus,
            m.cpu_model,
            m.kernel,
            m.load_start[0],
            m.load_end[0],
            self.t_end_s,
            self.dt_s * 1e3,
            self.repeat,
            switch_text(&m.switch_start),
            m.switch_end.as_ref().map_or("-".into(), switch_text),
            if self.agents_per_process > 1 {
                format!(
                    "\nmulti-process runs and floors host up to {} agents per agent process (`--agents-per-process`)",
                    self.agents_per_process
                )
            } else {
                String::new()
            },
        );
        let _ = writeln!(
            t,
            "{:<13} {:>4}  {:<18} {:>10} {:>9} {:>6}  {:<36} {:>7} {:>8} {:>7}",
            "mode", "N", "policy", "µs/step", "RT factor", "cores", "peak RSS MiB", "× floor", "× socket", "others"
        );
        for r in self.main_rows() {
            let _ = writeln!(t, "{}", line(r));
        }
        let sweep: Vec<&Row> = self
            .rows
            .iter()
            .filter(|r| r.mode != Mode::InProcess && !r.main)
            .collect();
        if !sweep.is_empty() {
            let _ = writeln!(
                t,
                "\npolicy sweep (µs/step of the floor and the multi-process run, ratio = multi / floor; CPU µs per step of all processes; cores and others of the multi-process run):"
            );
            let _ = writeln!(
                t,
                "{:>4}  {:<18} {:>10} {:>10} {:>7} {:>11} {:>11} {:>6} {:>7}",
                "N", "policy", "floor", "multi", "ratio", "floor CPU", "multi CPU", "cores", "others"
            );
            let mut ns: Vec<usize> = self.rows.iter().map(|r| r.agents).collect();
            ns.dedup();
            for n in ns {
                // The policies measured at this N, in the order they ran.
                let mut pols: Vec<Policy> = Vec::new();
                for r in self.rows.iter().filter(|r| r.agents == n) {
                    if let Some(q) = r.policy.filter(|q| !pols.contains(q)) {
                        pols.push(q);
                    }
                }
                for pol in pols {
                    let find = |mode| {
                        self.rows
                            .iter()
                            .find(|r| r.mode == mode && r.agents == n && r.policy == Some(pol))
                    };
                    let (f, mp) = (find(Mode::Floor), find(Mode::MultiProcess));
                    if f.is_none() && mp.is_none() {
                        continue;
                    }
                    let main = f.or(mp).is_some_and(|r| r.main);
                    let _ = writeln!(
                        t,
                        "{:>4}  {:<18} {:>10} {:>10} {:>7} {:>11} {:>11} {:>6} {:>7}",
                        n,
                        format!("{}{}", pol.label(), if main { " *" } else { "" }),
                        num(f.and_then(|r| r.us_per_step), 1),
                        num(mp.and_then(|r| r.us_per_step), 1),
                        num(mp.and_then(|r| r.floor_ratio), 2),
                        num(f.and_then(|r| r.cpu_us_per_step), 0),
                        num(mp.and_then(|r| r.cpu_us_per_step), 0),
                        num(mp.and_then(|r| r.cores), 2),
                        num(mp.map(|r| r.other_cores_mean), 2),
                    );
                }
            }
            let _ = writeln!(t, "(* = the main policy)");
            for b in &self.best {
                let _ = writeln!(
                    t,
                    "fastest at N = {}: {} ({:.1} µs/step){}",
                    b.agents,
                    b.policy.label(),
                    b.us_per_step,
                    b.main_over_best
                        .map(|x| format!("; the main policy is {x:.2}× that"))
                        .unwrap_or_default()
                );
            }
        }
        let _ = writeln!(t, "\nleast-squares fit µs/step = a + b·N:");
        for f in &self.fits {
            let _ = writeln!(t, "  {}", fit_label(f));
        }
        if let Some(o) = &self.over_floor {
            let _ = writeln!(t, "  {}", line_label("multi-process − floor", &o.fit, o.tail_exponent));
        }
        let _ = writeln!(t, "\ntargets:");
        let width = self
            .targets
            .iter()
            .map(|g| g.what.chars().count())
            .max()
            .unwrap_or(0)
            .max(62);
        for g in &self.targets {
            let unit = |v: String| format!("{v} {}", g.unit).trim_end().to_string();
            let _ = writeln!(
                t,
                "  {:<width$} {:>10}  (≤ {:<8})  {}",
                g.what,
                g.measured.map_or("-".into(), |m| unit(sig_against(m, g.limit))),
                unit(sig(g.limit)),
                match g.met {
                    Some(true) => "met",
                    Some(false) => "NOT MET",
                    None => "not measured",
                }
            );
        }
        // The same ratio against stock iceoryx2: what the run costs over a plain iceoryx2
        // loop, not what it adds to its own transport (which the target above judges).
        let socket = self
            .main_rows()
            .filter(|r| r.mode == Mode::MultiProcess)
            .filter_map(|r| r.socket_floor_ratio.map(|x| (x, r.agents)))
            .reduce(|a, b| if b.0 > a.0 { b } else { a });
        if let Some((x, n)) = socket {
            let _ = writeln!(
                t,
                "reference: multi-process / floor-socket (stock iceoryx2), worst over N: {x:.2} × (N = {n})"
            );
        }
        if self.targets.iter().any(|g| g.met == Some(false)) {
            let _ = writeln!(
                t,
                "what a missed target is made of: docs/BENCHMARKS.md (\"Why the ratio stays above 1.3\", \"Growth\")"
            );
        }
        t
    }

    /// bench.json and bench.csv.
    pub fn write(&self, dir: &Path) -> Result<(), Failure> {
        let json = serde_json::to_string_pretty(self).map_err(|e| Failure::run(format!("encoding bench.json: {e}")))?;
        std::fs::write(dir.join("bench.json"), json + "\n")?;
        let mut csv = String::from(
            "mode,agents,agents_per_process,placement,wait,spin_us,trajectory,main,runs,failed,us_per_step,us_per_step_min,us_per_step_max,realtime_factor,cores,\
             cpu_us_per_step,max_rss_kib,agent_rss_mean_kib,agent_rss_max_kib,plant_rss_kib,coordinator_rss_kib,agents_cpu_us_per_step,\
             plant_cpu_us_per_step,coordinator_cpu_us_per_step,launcher_cpu_us_per_step,p50_us,p99_us,floor_ratio,socket_floor_ratio,load1_mean,\
             other_cores_mean\n",
        );
        let o = |x: Option<f64>| x.filter(|v| v.is_finite()).map_or(String::new(), |v| format!("{v}"));
        for r in &self.rows {
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                r.mode.name(),
                r.agents,
                r.agents_per_process.map_or(String::new(), |k| k.to_string()),
                r.placement.unwrap_or(""),
                r.wait.unwrap_or(""),
                r.spin_us.map_or(String::new(), |us| us.to_string()),
                r.trajectory.unwrap_or(""),
                r.main,
                r.runs,
                r.failed,
                o(r.us_per_step),
                o(r.us_per_step_min),
                o(r.us_per_step_max),
                o(r.realtime_factor),
                o(r.cores),
                o(r.cpu_us_per_step),
                o(r.max_rss_kib),
                o(r.agent_rss_mean_kib),
                o(r.agent_rss_max_kib),
                o(r.plant_rss_kib),
                o(r.coordinator_rss_kib),
                o(r.agents_cpu_us_per_step),
                o(r.plant_cpu_us_per_step),
                o(r.coordinator_cpu_us_per_step),
                o(r.launcher_cpu_us_per_step),
                o(r.p50_us),
                o(r.p99_us),
                o(r.floor_ratio),
                o(r.socket_floor_ratio),
                o(Some(r.load1_mean)),
                o(Some(r.other_cores_mean)),
            );
        }
        std::fs::write(dir.join("bench.csv"), csv)?;
        Ok(())
    }
}

/// `multi-process: µs = 12.3 + 20.1·N (R² = 0.998)`.
pub fn fit_label(f: &ModeFit) -> String {
    line_label(f.mode.name(), &f.fit, f.tail_exponent)
}

/// `<what>: µs = a + b·N (R² = …)`, with the growth exponent at the largest N when known.
fn line_label(what: &str, fit: &LinearFit, tail_exponent: Option<f64>) -> String {
    format!(
        "{what}: µs = {} + {}·N (R² = {:.3}){}",
        sig(fit.a),
        sig(fit.b),
        fit.r2,
        tail_exponent
            .map(|e| format!(", growth exponent {e:.2} at the largest N"))
            .unwrap_or_default()
    )
}

/// Three significant digits, plain notation.
pub fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    let a = x.abs();
    let decimals = if a >= 100.0 {
        0
    } else if a >= 10.0 {
        1
    } else if a >= 1.0 {
        2
    } else {
        3
    };
    format!("{x:.decimals$}")
}

/// [`sig`], with as many more decimals (up to 6) as it takes to tell `x` from `limit`: a
/// verdict of "1.10 (≤ 1.10) NOT MET" reads as a bug; "1.1003 (≤ 1.10)" does not.
pub fn sig_against(x: f64, limit: f64) -> String {
    let base = sig(x);
    if base != sig(limit) || x == limit || !x.is_finite() {
        return base;
    }
    let decimals = base.split_once('.').map_or(0, |(_, d)| d.len());
    (decimals + 1..=decimals + 6)
        .map(|d| (format!("{x:.d$}"), format!("{limit:.d$}")))
        .find(|(v, l)| v != l)
        .map_or(base, |(v, _)| v)
}

fn num(x: Option<f64>, decimals: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("-".into(), |v| format!("{v:.decimals$}"))
}

fn mib(kib: Option<f64>) -> String {
    num(kib.map(|k| k / 1024.0), 1)
}

fn line(r: &Row) -> String {
    let policy = r.policy.map_or("-".into(), Policy::label);
    let rss = match r.mode {
        Mode::MultiProcess => format!(
            "agent {}/{} plant {} coord {}",
            mib(r.agent_rss_mean_kib),
            mib(r.agent_rss_max_kib),
            mib(r.plant_rss_kib),
            mib(r.coordinator_rss_kib)
        ),
        _ => format!("max {}", mib(r.max_rss_kib)),
    };
    let failed = if r.failed > 0 {
        format!("  ({} failed)", r.failed)
    } else {
        String::new()
    };
    format!(
        "{:<13} {:>4}  {:<18} {:>10} {:>9} {:>6}  {:<36} {:>7} {:>8} {:>7}{failed}",
        r.mode.name(),
        r.agents,
        policy,
        num(r.us_per_step, 1),
        r.realtime_factor.map_or("-".into(), |f| format!("{}×", sig(f))),
        num(r.cores, 2),
        rss,
        num(r.floor_ratio, 2),
        num(r.socket_floor_ratio, 2),
        num(Some(r.other_cores_mean), 2),
    )
}

/// The fastest multi-process policy per N, when more than one was measured.
fn best_policies(rows: &[Row]) -> Vec<Best> {
    let mut ns: Vec<usize> = rows.iter().map(|r| r.agents).collect();
    ns.sort_unstable();
    ns.dedup();
    ns.into_iter()
        .filter_map(|n| {
            let multi: Vec<&Row> = rows
                .iter()
                .filter(|r| r.mode == Mode::MultiProcess && r.agents == n && r.us_per_step.is_some())
                .collect();
            if multi.len() < 2 {
                return None;
            }
            let b = multi.iter().min_by(|a, b| {
                a.us_per_step
                    .unwrap_or(f64::MAX)
                    .total_cmp(&b.us_per_step.unwrap_or(f64::MAX))
            })?;
            let policy = b.policy?;
            let best_us = b.us_per_step?;
            let main = multi.iter().find(|r| r.main).and_then(|r| r.us_per_step);
            Some(Best {
                agents: n,
                policy,
                us_per_step: best_us,
                main_over_best: main.map(|m| m / best_us),
            })
        })
        .collect()
}

/// `, K agents per process` for K > 1.
fn shape_text(k: usize) -> String {
    if k > 1 {
        format!(", {k} agents per process")
    } else {
        String::new()
    }
}

/// The targets, judged on the main rows (for the multi-process ones, in the shape
/// measured: one process per UAV unless `--agents-per-process` says otherwise).
fn targets(rows: &[Row], fits: &[ModeFit], p: &Plan) -> Vec<Target> {
    let shape = shape_text(p.agents_per_process);
    let main = |mode: Mode, n: usize| rows.iter().find(|r| r.mode == mode && r.agents == n && r.main);
    // The in-process targets are for the paper's 30 s (6000 steps): µs per step × 6000.
    let steps_30s = (30.0 / p.dt_s).round();
    let horizon = if (p.t_end_s - 30.0).abs() < 1e-9 {
        String::new()
    } else {
        format!(" (from {} s runs)", p.t_end_s)
    };
    let mut t = vec![];
    let mut push = |what: String, measured: Option<f64>, limit: f64, unit: &'static str| {
        t.push(Target {
            what,
            measured,
            limit,
            unit,
            met: measured.map(|m| m <= limit),
        })
    };
    let ip = |n| main(Mode::InProcess, n).and_then(|r| r.us_per_step);
    // The loop's CPU time too: on a shared machine the wall time includes waiting for a CPU.
    let ip_cpu = |n| main(Mode::InProcess, n).and_then(|r| r.cpu_us_per_step);
    push(
        format!("in-process, paper (N = 3), 30 s, wall{horizon}"),
        ip(3).map(|u| u * steps_30s * 1e-3),
        30.0,
        "ms",
    );
    push(
        format!("in-process, paper (N = 3), 30 s, CPU time{horizon}"),
        ip_cpu(3).map(|u| u * steps_30s * 1e-3),
        30.0,
        "ms",
    );
    push(
        format!("in-process, N = 100, 30 s, wall{horizon}"),
        ip(100).map(|u| u * steps_30s * 1e-6),
        1.0,
        "s",
    );
    let mp = |n| main(Mode::MultiProcess, n);
    let worst = rows
        .iter()
        .filter(|r| r.mode == Mode::MultiProcess && r.main)
        .filter_map(|r| r.floor_ratio.map(|x| (x, r.agents)))
        .reduce(|a, b| if b.0 > a.0 { b } else { a });
    push(
        match worst {
            Some((_, n)) => format!("multi-process / floor, worst over N (N = {n}){shape}"),
            None => format!("multi-process / floor, worst over N{shape}"),
        },
        worst.map(|w| w.0),
        1.3,
        "×",
    );
    push(
        format!("multi-process, N = 3, per step{shape}"),
        mp(3).and_then(|r| r.us_per_step),
        60.0,
        "µs",
    );
    push(
        format!("multi-process, N = 100, per step{shape}"),
        mp(100).and_then(|r| r.us_per_step).map(|u| u * 1e-3),
        1.5,
        "ms",
    );
    for mode in [Mode::InProcess, Mode::MultiProcess] {
        push(
            format!(
                "{}: growth exponent at the largest N (1 = linear){}",
                mode.name(),
                if mode == Mode::MultiProcess { shape.as_str() } else { "" }
            ),
            fits.iter().find(|f| f.mode == mode).and_then(|f| f.tail_exponent),
            // 10 % over linear is within this machine's run-to-run noise.
            1.1,
            "",
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_over_its_limit_is_printed_apart_from_it() {
        assert_eq!(sig_against(1.1003, 1.1), "1.1003");
        assert_eq!(sig_against(1.0996, 1.1), "1.0996");
        assert_eq!(sig_against(30.04, 30.0), "30.04");
        // Apart already, or equal: three significant digits as everywhere else.
        assert_eq!(sig_against(1.56, 1.3), "1.56");
        assert_eq!(sig_against(1.1, 1.1), "1.10");
        assert_eq!(sig_against(f64::NAN, 1.1), "-");
    }
}

//! `swarm compare`: every registered mechanism run across processes on one scenario, a fair
//! baseline (each mechanism with a tunable weight — DETCM/SETCM: σ₁ — tuned to DSTCM's
//! accuracy), the value of communication, a stronger disturbance, and the paper's Tables 2–3
//! beside ours — report.md, tables.json, figures/. See docs/compare.md.

mod paper;
mod plan;
mod report_md;
mod runs;
mod tables;
mod traj;
mod tune;

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use clap::Args;
use dstc_core::scenario::Scenario;
use dstc_core::trigger::{Entry, Registry};
use dstc_rundir::output::Summary;
use indicatif::{ProgressBar, ProgressStyle};

use crate::outdir;
use crate::{Failure, ResultExt};
use plan::Plan;
use tables::{Baseline, RunResult, RunRow, Set, Tables};

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Scenario TOML file overriding any subset of the paper scenario.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Output directory (must not exist, or be empty). Default: runs/compare-<scenario>-<timestamp>/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// "Equal accuracy": the tuned DETCM/SETCM's ITAE (UAV 2, mean ratio over the channels) may
    /// exceed DSTCM's by at most this many percent.
    #[arg(long, value_name = "PCT", default_value_t = DEFAULT_TOLERANCE_PCT)]
    pub tolerance_pct: f64,
    /// Scale of the disturbances in the stronger-disturbance experiment (0 skips it).
    #[arg(long, value_name = "S", default_value_t = DEFAULT_DISTURBANCE_SCALE)]
    pub disturbance_scale: f64,
    /// Child runs at a time (on 2 cores one at a time was as fast as two; docs/compare.md).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_JOBS)]
    pub jobs: usize,
}

const DEFAULT_TOLERANCE_PCT: f64 = 1.0;
const DEFAULT_DISTURBANCE_SCALE: f64 = 8.0;
const DEFAULT_JOBS: usize = 1;
/// The mechanism whose accuracy the tuned baselines match.
const REFERENCE: &str = "dstcm";

pub fn run(a: &CompareArgs) -> Result<(), Failure> {
    let pb = if std::io::stderr().is_terminal() {
        let pb = ProgressBar::new(0);
        pb.set_style(
            ProgressStyle::with_template("{spinner} compare [{bar:30}] {pos}/{len} runs {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        pb.enable_steady_tick(std::time::Duration::from_millis(120));
        pb
    } else {
        ProgressBar::hidden()
    };
    let r = compare(a, &pb);
    pb.finish_and_clear();
    let (text, dir) = r?;
    print!("{text}");
    println!("→ {}", dir.display());
    Ok(())
}

fn check_args(a: &CompareArgs) -> Result<(), Failure> {
    if !(a.tolerance_pct.is_finite() && a.tolerance_pct > 0.0) {
        return Err(Failure::input(format!(
            "--tolerance-pct must be > 0 (got {})",
            a.tolerance_pct
        )));
    }
    if !(a.disturbance_scale.is_finite() && a.disturbance_scale >= 0.0) {
        return Err(Failure::input(format!(
            "--disturbance-scale must be ≥ 0 (got {})",
            a.disturbance_scale
        )));
    }
    if a.jobs < 1 {
        return Err(Failure::input("--jobs must be ≥ 1"));
    }
    Ok(())
}

/// The command line that reproduces this comparison.
fn command_line(a: &CompareArgs, out: &Path) -> String {
    let mut c = String::from("swarm compare");
    if let Some(s) = &a.scenario {
        c += &format!(" --scenario {}", s.display());
    }
    if a.tolerance_pct != DEFAULT_TOLERANCE_PCT {
        c += &format!(" --tolerance-pct {}", a.tolerance_pct);
    }
    if a.disturbance_scale != DEFAULT_DISTURBANCE_SCALE {
        c += &format!(" --disturbance-scale {}", a.disturbance_scale);
    }
    if a.jobs != DEFAULT_JOBS {
        c += &format!(" --jobs {}", a.jobs);
    }
    c + &format!(" --out {}", out.display())
}

/// Runs the comparison into a staged directory; returns the stdout table and the directory.
fn compare(a: &CompareArgs, pb: &ProgressBar) -> Result<(String, PathBuf), Failure> {
    let wall = Instant::now();
    check_args(a)?;
    let (base, base_file) = match &a.scenario {
        Some(p) => {
            let s = Scenario::load(p).or_input()?;
            let abs = std::fs::canonicalize(p).map_err(|e| Failure::input(format!("{}: {e}", p.display())))?;
            (s, Some(abs))
        }
        None => (Scenario::default(), None),
    };
    let resolved = base.resolve().or_input()?;
    // Every mechanism runs across processes, `--jobs` at a time: refuse a swarm that cannot,
    // before the in-process tuning spends minutes on it.
    crate::limits::check_memory(base.agents, a.jobs, crate::limits::available_memory_bytes())?;
    crate::limits::fit_open_files(
        &resolved.graph,
        crate::policy::auto_agents_per_process(base.agents),
        true,
        dstc_node::raise_open_files_limit(),
    )?;
    if base.comm_delay_steps == 0 {
        return Err(Failure::input(
            "comm_delay_steps = 0 cannot run across processes (compare runs every mechanism multi-process)",
        ));
    }
    let focus = tune::focus_uav(base.agents) - 1;
    let target = a
        .out
        .clone()
        .unwrap_or_else(|| outdir::default_dir("compare", &base.name));
    let staged = outdir::stage(&target)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    let interrupted = || Failure::interrupted("interrupted; no comparison written");

    // 1. The fair baseline, in-process: DSTCM's accuracy is the target.
    let reg = Registry::builtin();
    let lookup = |m: &str| reg.lookup(m).or_input();
    pb.set_message("tuning the weights in-process");
    let t_tune = Instant::now();
    let reference = tune::evaluate(&tune::with(&base, lookup(REFERENCE)?, None)?)?;
    if let Some(t) = reference.diverged_at_s {
        return Err(Failure::run(format!(
            "DSTCM diverges on scenario {} at t = {t:.3} s; there is no accuracy to match",
            base.name
        )));
    }
    let goal = tune::Target {
        reference: &reference.metrics[focus],
        focus,
        tolerance: a.tolerance_pct / 100.0,
    };
    let tunings: Vec<tune::Tuning> = std::thread::scope(|sc| {
        let hs: Vec<_> = reg
            .tunable()
            .map(|m: &Entry| {
                let (base, goal, stop) = (&base, &goal, &*stop);
                sc.spawn(move || tune::tune(base, m, goal, stop))
            })
            .collect();
        hs.into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(Failure::run("the tuning thread panicked")))
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    if stop.load(Ordering::SeqCst) {
        return Err(interrupted());
    }

    // 2. The plan: every mechanism, the tuned baselines, the stronger disturbance.
    let sdir = staged.tmp.join("scenarios");
    let rdir = staged.tmp.join("runs");
    let logs = staged.tmp.join("logs");
    for d in [&sdir, &rdir, &logs] {
        std::fs::create_dir_all(d)?;
    }
    let (plans, disturbance) = plan::plan_runs(reg, &base, base_file.as_deref(), &tunings, a.disturbance_scale, &sdir)?;
    let jobs: Vec<runs::Job> = plans
        .iter()
        .map(|p| {
            let out = rdir.join(&p.name);
            // A 10 s step deadline: a loaded machine must not fail a run (the launcher still
            // notices a dead process at once, by reaping it).
            let mut args: Vec<OsString> = [
                "run",
                "--mechanism",
                p.mechanism,
                "--quiet",
                "--step-timeout-ms",
                "10000",
                "--out",
            ]
            .map(OsString::from)
            .into();
            args.push(out.clone().into());
            if let Some(f) = &p.scenario_file {
                args.push("--scenario".into());
                args.push(f.clone().into());
            }
            runs::Job {
                name: p.name.clone(),
                args,
                out,
                may_diverge: p.set == Set::Disturbance,
            }
        })
        .collect();

    // 3. The runs, across processes.
    pb.set_length(jobs.len() as u64);
    pb.set_position(0);
    let t_runs = Instant::now();
    let exe = std::env::current_exe().map_err(|e| Failure::run(format!("cannot locate swarm: {e}")))?;
    let done = runs::run_all(&exe, &jobs, a.jobs, &logs, &stop, pb)?;
    let t_read = Instant::now();

    // 4. Figures (two threads) while this thread reads the runs.
    pb.set_message("figures and trajectories");
    let figdir = staged.tmp.join("figures");
    std::fs::create_dir_all(&figdir)?;
    let run_dir = |n: &str| rdir.join(n);
    let compare_runs: Vec<(String, PathBuf)> = plans
        .iter()
        .filter(|p| p.set == Set::Paper)
        .map(|p| (p.name.clone(), run_dir(&p.name)))
        .collect();
    let x8_dstcm = plans
        .iter()
        .zip(&done)
        .find(|(p, d)| {
            p.set == Set::Disturbance && !p.tuned && p.mechanism == REFERENCE && d.ended == runs::Ended::Completed
        })
        .map(|(p, _)| {
            (
                run_dir(&p.name),
                disturbance.as_ref().map(|d| d.scenario.clone()).unwrap_or_default(),
            )
        });
    let (fig_a, fig_b, results) = std::thread::scope(|sc| {
        let fa = sc.spawn(|| -> Result<(), Failure> {
            crate::figures::render_run(&run_dir("dstcm"), &staged.tmp.join(".fig-run"))?;
            if let Some((dir, stem)) = &x8_dstcm {
                crate::figures::render_run(dir, &figdir.join(stem))?;
            }
            Ok(())
        });
        let fb =
            sc.spawn(|| crate::figures::render_compare(&compare_runs, &staged.tmp.join(".fig-compare")).map(|_| ()));
        let results = plans
            .iter()
            .zip(&done)
            .map(|(p, d)| read_run(p, d, &run_dir(&p.name)))
            .collect::<Result<Vec<_>, _>>();
        let join = |h: std::thread::ScopedJoinHandle<'_, Result<(), Failure>>| {
            h.join()
                .unwrap_or_else(|_| Err(Failure::run("figures: the rendering thread panicked")))
        };
        (join(fa), join(fb), results)
    });
    let results = results?;
    if stop.load(Ordering::SeqCst) {
        return Err(interrupted());
    }
    for r in [fig_a, fig_b] {
        match r {
            Ok(()) => {}
            Err(f) if f.is_interrupted() => return Err(f),
            Err(f) => return Err(Failure::run(format!("figures failed: {f}"))),
        }
    }
    gather_figures(&staged.tmp.join(".fig-run"), &figdir, "")?;
    gather_figures(&staged.tmp.join(".fig-compare"), &figdir, "compare-")?;
    let figs = report_md::Figures {
        main: pngs(&figdir, "figures")?,
        disturbance: x8_dstcm
            .as_ref()
            .map(|(_, stem)| pngs(&figdir.join(stem), &format!("figures/{stem}")))
            .transpose()?
            .unwrap_or_default(),
    };

    // 5. Tables, report.
    let find = |n: &str| results.iter().find(|r| r.name == n);
    let x8_ref = disturbance
        .as_ref()
        .and_then(|d| find(&format!("{}-dstcm", d.scenario)));
    let mut rows = BTreeMap::new();
    for r in &results {
        let reference = match r.set {
            Set::Paper => find("dstcm"),
            Set::Disturbance => x8_ref,
        };
        let row = tables::run_row(r, focus, reference);
        if !row.messages.counts_agree {
            return Err(Failure::run(format!(
                "the {} run's message counts disagree: sent {}, received {:?}, dropped {}, triggers {}",
                r.name,
                row.messages.broadcasts_sent,
                row.messages.broadcasts_received_by_coordinator,
                row.messages.broadcasts_dropped,
                row.messages.triggers_total
            )));
        }
        rows.insert(r.name.clone(), row);
    }
    let get = |n: &str| -> Result<&RunRow, Failure> { rows.get(n).ok_or_else(|| Failure::run(format!("no {n} run"))) };
    let dstcm = get("dstcm")?;
    let baseline = tunings
        .iter()
        .map(|t| {
            let row = get(&format!("{}-tuned", t.mechanism))?;
            Ok(Baseline {
                mechanism: t.mechanism.clone(),
                run: row.name.clone(),
                parameter: t.parameter.clone(),
                symbol: t.symbol.clone(),
                weight: t.weight,
                reached: t.reached,
                broadcasts_sent: row.messages.broadcasts_sent,
                dstcm_broadcasts_sent: dstcm.messages.broadcasts_sent,
                messages_ratio: row.messages.broadcasts_sent as f64 / dstcm.messages.broadcasts_sent.max(1) as f64,
                accuracy_ratio: row.accuracy_ratio,
                monitoring_window: tables::monitoring_window(row),
                dstcm_monitoring_window: tables::monitoring_window(dstcm),
            })
        })
        .collect::<Result<Vec<_>, Failure>>()?;
    let communication = Some(tables::communication(get("none")?, dstcm));
    let command = command_line(a, &target);
    let mut t = Tables {
        scenario: base.name.clone(),
        command,
        focus_uav: focus as u32 + 1,
        channels: dstc_core::CHANNELS,
        horizon_s: base.t_end,
        window_s: base.metrics.window_s,
        mechanisms: reg.names().map(String::from).collect(),
        order: plans.iter().map(|p| p.name.clone()).collect(),
        runs: rows,
        accuracy: tables::Accuracy {
            measure: format!("UAV {}'s ITAE relative to DSTCM's, averaged over V, φ, θ, ψ", focus + 1),
            reference: "dstcm".into(),
            tolerance_pct: a.tolerance_pct,
        },
        tuning: tunings.iter().map(|t| (t.mechanism.clone(), t.clone())).collect(),
        baseline,
        communication,
        disturbance,
        paper: tables::PaperTables::new(),
        wall_s: 0.0,
        timing: tables::Timing {
            tuning_s: (t_runs - t_tune).as_secs_f64(),
            runs_s: (t_read - t_runs).as_secs_f64(),
            figures_and_analysis_s: t_read.elapsed().as_secs_f64(),
        },
    };
    t.wall_s = wall.elapsed().as_secs_f64();
    let is_paper = base == Scenario::default();
    std::fs::write(staged.tmp.join("report.md"), report_md::render(&t, &figs, is_paper))?;
    let json = serde_json::to_string_pretty(&t).map_err(|e| Failure::run(format!("cannot encode tables: {e}")))?;
    std::fs::write(staged.tmp.join("tables.json"), json + "\n")?;
    let text = report_md::stdout_table(&t);
    let dir = staged.commit()?;
    Ok((text, dir))
}

/// Reads a finished run's summary and trajectory.
fn read_run(p: &Plan, d: &runs::Done, dir: &Path) -> Result<RunResult, Failure> {
    let read = |f: &str| {
        std::fs::read_to_string(dir.join(f))
            .map_err(|e| Failure::run(format!("the {} run: cannot read {f}: {e}", p.name)))
    };
    let summary: Summary = serde_json::from_str(&read("summary.json")?)
        .map_err(|e| Failure::run(format!("the {} run: summary.json: {e}", p.name)))?;
    // The adjacency and parameters of what the run actually ran.
    let resolved = Scenario::from_toml(
        &read("scenario.toml")?,
        &dir.join("scenario.toml").display().to_string(),
    )
    .and_then(|s| s.resolve())
    .map_err(|e| Failure::run(format!("the {} run: {e}", p.name)))?;
    let traj = traj::analyse(&dir.join("trajectory.csv"), &resolved)?;
    Ok(RunResult {
        name: p.name.clone(),
        mechanism: p.mechanism,
        set: p.set,
        sigma1: p.sigma1,
        tuned: p.tuned,
        summary,
        traj,
        wall_s: d.wall_s,
        attempts: d.attempts,
    })
}

/// Moves the files rendered into `from` into `to` (prefixing `prefix` on a name clash), then
/// removes `from`.
fn gather_figures(from: &Path, to: &Path, prefix: &str) -> Result<(), Failure> {
    let Ok(entries) = std::fs::read_dir(from) else {
        return Ok(());
    };
    for e in entries {
        let e = e?;
        let name = e.file_name();
        let mut dest = to.join(&name);
        if dest.exists() {
            dest = to.join(format!("{prefix}{}", name.to_string_lossy()));
        }
        std::fs::rename(e.path(), dest)?;
    }
    std::fs::remove_dir_all(from)?;
    Ok(())
}

/// The PNGs of `dir`, sorted, as `<rel>/<file>`.
fn pngs(dir: &Path, rel: &str) -> Result<Vec<String>, Failure> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(vec![]);
    };
    let mut out = Vec::new();
    for e in entries {
        let name = e?.file_name().to_string_lossy().into_owned();
        if name.ends_with(".png") {
            out.push(format!("{rel}/{name}"));
        }
    }
    out.sort();
    Ok(out)
}

//! `swarm run`.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use common::output::Summary;
use common::scenario::{Resolved, Scenario};
use common::sim::{self, Outcome, Recorder, RunFiles};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::RunArgs;
use crate::multi;
use crate::outdir;
use crate::Failure;

/// The scenario of a run: the file (or the paper default) with the flags applied, validated.
pub fn resolve(a: &RunArgs) -> Result<Resolved, Failure> {
    let mut s = match &a.scenario {
        Some(p) => Scenario::load(p).map_err(|e| Failure::Input(e.to_string()))?,
        None => Scenario::default(),
    };
    if let Some(m) = a.mechanism {
        s.mechanism = m;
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
    s.resolve().map_err(|e| Failure::Input(e.to_string()))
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

pub fn run(a: &RunArgs) -> Result<(), Failure> {
    let wall = Instant::now();
    let r = resolve(a)?;
    if !(a.realtime.is_finite() && a.realtime >= 0.0) {
        return Err(Failure::Input(format!("--realtime must be ≥ 0 (got {})", a.realtime)));
    }
    if a.in_process && a.realtime > 0.0 {
        return Err(Failure::Input(
            "--realtime paces the multi-process run; it has no effect with --in-process".into(),
        ));
    }
    if !a.in_process && r.scenario.comm_delay_steps == 0 {
        return Err(Failure::Input(
            "comm_delay_steps = 0 needs --in-process (across processes a broadcast is used from the next step)".into(),
        ));
    }
    let target = a
        .out
        .clone()
        .unwrap_or_else(|| outdir::default_dir(&r.scenario.name, r.scenario.mechanism.name()));
    let staged = outdir::stage(&target)?;
    let files = RunFiles::new(&staged.tmp);
    if !a.in_process {
        let interrupted = Arc::new(AtomicBool::new(false));
        let flag = interrupted.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
        let opt = multi::MultiOptions {
            realtime: a.realtime,
            step_timeout_ms: step_timeout_ms(&r, a.realtime),
        };
        let summary = multi::run(&r, &staged.tmp, &opt, &interrupted, wall, progress_bar(a, r.steps))?;
        write_summary(&files, &summary)?;
        let dir = staged.commit()?;
        let outcome = match &summary.divergence {
            Some(d) => Outcome::Diverged(d.clone()),
            None => Outcome::Completed,
        };
        if summary.interrupted {
            return Err(Failure::Interrupted(format!(
                "interrupted; partial results in {}",
                dir.display()
            )));
        }
        if let Some(f) = &summary.failure {
            return Err(Failure::Run(format!("run failed: {f}; see {}", dir.display())));
        }
        return report(a, &summary, &dir, &outcome);
    }
    let mut rec = Recorder::create(&files, &r)?;
    let pb = progress_bar(a, r.steps);
    let (outcome, loop_s) = sim::run_in_process(&r, &mut rec, |k| {
        if let Some(pb) = &pb {
            pb.set_position(k);
        }
    })?;
    if let Some(pb) = pb {
        pb.finish_and_clear();
    }
    let summary = sim::summarize(&r, rec, &outcome, wall.elapsed().as_secs_f64(), loop_s, "in-process")?;
    write_summary(&files, &summary)?;
    let dir = staged.commit()?;
    report(a, &summary, &dir, &outcome)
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

fn write_summary(files: &RunFiles, s: &Summary) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(s).map_err(|e| Failure::Run(format!("cannot encode summary: {e}")))?;
    std::fs::write(files.summary(), text + "\n")?;
    Ok(())
}

fn report(a: &RunArgs, s: &Summary, dir: &std::path::Path, outcome: &Outcome) -> Result<(), Failure> {
    if let Outcome::Diverged(d) = outcome {
        return Err(Failure::Run(format!(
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
        println!(
            "{}: {} UAVs, {} steps, {} broadcasts ({:.2}% fewer than periodic), constraints {}, {:.3} s → {}",
            s.status,
            s.agents,
            s.steps,
            s.messages.broadcasts_sent,
            s.messages.reduction_pct,
            if s.constraints_held { "held" } else { "VIOLATED" },
            s.wall_s,
            dir.display()
        );
    }
    Ok(())
}

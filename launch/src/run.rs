//! `swarm run`.

use std::io::IsTerminal;
use std::time::Instant;

use common::output::Summary;
use common::scenario::{Resolved, Scenario};
use common::sim::{self, Outcome, Recorder, RunFiles};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::RunArgs;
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
    if !a.in_process {
        return Err(Failure::Input(
            "multi-process runs are not built yet; use --in-process".into(),
        ));
    }
    let target = a
        .out
        .clone()
        .unwrap_or_else(|| outdir::default_dir(&r.scenario.name, r.scenario.mechanism.name()));
    let staged = outdir::stage(&target)?;
    let files = RunFiles::new(&staged.tmp);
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

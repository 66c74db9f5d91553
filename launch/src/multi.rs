//! The multi-process run: spawns the coordinator, the plant and one agent per UAV, watches
//! them, reaps every one, cleans the run's iceoryx2 resources and composes the summary from
//! the processes' reports.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::node::{self, AgentReport, CoordinatorReport, PlantReport};
use common::output::{Summary, Timing};
use common::scenario::Resolved;
use common::sim::{compose_summary, TrajectoryReport};

use crate::Failure;

/// Options of a multi-process run beyond the scenario.
pub struct MultiOptions {
    pub realtime: f64,
    pub step_timeout_ms: u64,
}

/// A child process of the run.
struct Proc {
    name: String,
    child: Child,
    status: Option<std::process::ExitStatus>,
}

/// The binaries live next to `swarm`.
fn binary(name: &str) -> Result<PathBuf, Failure> {
    let exe = std::env::current_exe().map_err(|e| Failure::Run(format!("cannot locate swarm: {e}")))?;
    let p = exe.with_file_name(name);
    if p.exists() {
        Ok(p)
    } else {
        Err(Failure::Run(format!(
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

fn spawn(name: &str, bin: &Path, args: &[String], logs: &Path) -> Result<Proc, Failure> {
    let log = File::create(logs.join(format!("{name}.log")))?;
    let child = Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .spawn()
        .map_err(|e| Failure::Run(format!("cannot start {name} ({}): {e}", bin.display())))?;
    Ok(Proc {
        name: name.into(),
        child,
        status: None,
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
        return Err(Failure::Input(
            "comm_delay_steps = 0 needs --in-process (across processes a broadcast is used from the next step)".into(),
        ));
    }
    let (agent_bin, plant_bin, coord_bin) = (
        binary("swarm-agent")?,
        binary("swarm-plant")?,
        binary("swarm-coordinator")?,
    );
    let scenario_file = dir.join("scenario.toml");
    std::fs::write(&scenario_file, s.to_toml().map_err(|e| Failure::Run(e.to_string()))?)?;
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs)?;
    let run_id = new_run_id();
    let common_args = vec![
        "--run-id".to_string(),
        run_id.clone(),
        "--scenario".into(),
        scenario_file.display().to_string(),
        "--dir".into(),
        dir.display().to_string(),
        "--step-timeout-ms".into(),
        opt.step_timeout_ms.to_string(),
    ];
    let spawn_unix = node::unix_s();
    let mut procs = Vec::with_capacity(n + 2);
    let mut coord_args = vec!["--realtime".to_string(), opt.realtime.to_string()];
    coord_args.extend(common_args.iter().cloned());
    let started = (|| -> Result<(), Failure> {
        procs.push(spawn("coordinator", &coord_bin, &coord_args, &logs)?);
        procs.push(spawn("plant", &plant_bin, &common_args, &logs)?);
        for id in 1..=n {
            let mut args = vec!["--id".to_string(), id.to_string()];
            args.extend(common_args.iter().cloned());
            procs.push(spawn(&format!("agent-{id}"), &agent_bin, &args, &logs)?);
        }
        Ok(())
    })();
    let outcome = match started {
        Ok(()) => supervise(&mut procs, interrupted, progress.as_ref()),
        Err(e) => Err(e),
    };
    // Whatever happened: nobody survives, everybody is reaped, the run's shared memory goes.
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        let _ = p.child.kill();
        p.status = p.child.wait().ok();
    }
    if let Err(e) = common::transport::cleanup_run(&run_id) {
        tracing::warn!("cleaning the run's iceoryx2 resources: {e}");
    }
    let first_failure = outcome?;
    let was_interrupted = interrupted.load(Ordering::SeqCst);
    summarize(r, dir, spawn_unix, wall, first_failure, was_interrupted)
}

/// Waits for every child. Returns the first failure ("plant exited with status 1: <last log
/// line>"), if any. On a failure or an interrupt the others get SIGTERM, then SIGKILL.
fn supervise(
    procs: &mut [Proc],
    interrupted: &Arc<AtomicBool>,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Option<String>, Failure> {
    let mut failure: Option<String> = None;
    let mut stop_since: Option<Instant> = None;
    loop {
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            if let Some(st) = p.child.try_wait()? {
                p.status = Some(st);
                if !st.success() && failure.is_none() && !interrupted.load(Ordering::SeqCst) {
                    failure = Some(format!("{} exited with {st}", p.name));
                }
            }
        }
        if procs.iter().all(|p| p.status.is_some()) {
            if let Some(pb) = progress {
                pb.finish_and_clear();
            }
            return Ok(failure);
        }
        if let Some(pb) = progress {
            pb.tick();
        }
        if (failure.is_some() || interrupted.load(Ordering::SeqCst)) && stop_since.is_none() {
            stop_since = Some(Instant::now());
            procs.iter().for_each(|p| signal(p, libc::SIGTERM));
        }
        if stop_since.is_some_and(|t| t.elapsed() > Duration::from_millis(1500)) {
            procs.iter().for_each(|p| signal(p, libc::SIGKILL));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn last_error_line(dir: &Path, name: &str) -> Option<String> {
    let text = std::fs::read_to_string(dir.join("logs").join(format!("{name}.log"))).ok()?;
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
) -> Result<Summary, Failure> {
    let n = r.scenario.agents;
    let plant: Option<PlantReport> = node::read_report(&node::plant_report_path(dir)).ok();
    let coord: Option<CoordinatorReport> = node::read_report(&node::coordinator_report_path(dir)).ok();
    let agents: Vec<Option<AgentReport>> = (1..=n as u32)
        .map(|id| node::read_report(&node::agent_report_path(dir, id)).ok())
        .collect();
    let traj = plant
        .as_ref()
        .map(|p| p.trajectory.clone())
        .unwrap_or(TrajectoryReport {
            sha256: String::new(),
            rows: 0,
            uavs: vec![],
        });
    let sent: u64 = agents.iter().flatten().map(|a| a.broadcasts.iter().sum::<u64>()).sum();
    let timing = match &coord {
        Some(c) if c.step0_unix_s > 0.0 => Timing {
            startup_s: c.step0_unix_s - spawn_unix,
            loop_s: c.end_unix_s - c.step0_unix_s,
            us_per_step: if r.steps > 0 {
                (c.end_unix_s - c.step0_unix_s) * 1e6 / r.steps as f64
            } else {
                0.0
            },
        },
        _ => Timing::default(),
    };
    let mut summary = compose_summary(
        r,
        &traj,
        sent,
        plant.as_ref().and_then(|p| p.divergence.clone()),
        timing,
        "multi-process",
    );
    summary.wall_s = wall.elapsed().as_secs_f64();
    summary.messages.broadcasts_received_by_coordinator = coord.as_ref().map(|c| c.broadcasts_received());
    summary.messages.controls = plant.as_ref().map(|p| p.controls_received);
    summary.messages.states = plant.as_ref().map(|p| p.states_sent);
    summary.interrupted = interrupted;
    if interrupted {
        summary.status = "interrupted".into();
    } else if let Some(f) = failure {
        let detail = f.split_whitespace().next().and_then(|name| last_error_line(dir, name));
        summary.status = "failed".into();
        summary.failure = Some(match detail {
            Some(d) => format!("{f}: {d}"),
            None => f,
        });
    } else if summary.status == "completed" {
        // The counts must agree: sent by the agents, received by the coordinator, rows of
        // triggers.csv, and the triggers the agents reported in their telemetry.
        let rows = std::fs::read_to_string(dir.join("triggers.csv"))
            .map(|t| t.lines().count().saturating_sub(1) as u64)
            .unwrap_or(0);
        let telemetry: u64 = traj.uavs.iter().flatten().map(|m| m.triggers).sum();
        let received = summary.messages.broadcasts_received_by_coordinator.unwrap_or(0);
        let missing_reports = agents.iter().filter(|a| a.is_none()).count();
        if sent != received || sent != rows || sent != telemetry || missing_reports > 0 || traj.rows == 0 {
            summary.status = "failed".into();
            summary.failure = Some(format!(
                "message counts disagree: sent {sent}, received by the coordinator {received}, triggers.csv rows {rows}, triggers in telemetry {telemetry}, missing agent reports {missing_reports}"
            ));
        }
    }
    Ok(summary)
}

//! The multi-process runs of a comparison: each one a child `swarm run` (which itself starts
//! the coordinator, the plant and the agents), a few at a time, with a progress display.
//! On a failure or Ctrl-C every running child is stopped (SIGTERM, which `swarm run` handles
//! by stopping its own processes) and reaped before compare returns.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use dstc_rundir::output::Status;
use indicatif::ProgressBar;

use crate::child::{self, Child, Exit, Output};
use crate::{Failure, ResultExt};

/// One child run.
#[derive(Clone, Debug)]
pub struct Job {
    /// Run name: the directory under `runs/` and the label in the report.
    pub name: String,
    /// Arguments after `swarm`.
    pub args: Vec<OsString>,
    /// The run directory the child writes.
    pub out: PathBuf,
    /// A divergence is a result here (the stronger disturbance), not a failure.
    pub may_diverge: bool,
}

/// How a child run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ended {
    Completed,
    /// Exit 1 with `status: "diverged"` in its summary.
    Diverged,
}

/// A finished child run.
#[derive(Clone, Debug)]
pub struct Done {
    pub ended: Ended,
    /// Spawn to exit of the last attempt (s).
    pub wall_s: f64,
    /// 1, or 2 when the first attempt failed and was retried.
    pub attempts: u32,
}

/// A run that fails for a reason other than bad input or a divergence (both deterministic)
/// is started once more: on a heavily loaded machine a process can miss the 2 s step
/// deadline of the lockstep protocol, and the runs are deterministic, so a second attempt
/// that completes gives the same numbers.
const MAX_ATTEMPTS: u32 = 2;

/// How long a stopped child gets to stop its processes before SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(10);
const POLL: Duration = Duration::from_millis(5);

/// A running job.
struct Running {
    job: usize,
    child: Child,
}

/// The running jobs; stopped and reaped together on drop, whatever happened.
struct Children(Vec<Running>);

impl Drop for Children {
    fn drop(&mut self) {
        let mut children: Vec<Child> = self.0.drain(..).map(|r| r.child).collect();
        child::stop_all(&mut children, STOP_GRACE);
    }
}

/// Log file of a child's stdout and stderr.
pub fn log_path(logs: &Path, name: &str) -> PathBuf {
    logs.join(format!("run-{name}.log"))
}

/// The child's own one-line error (`error: …` from `swarm run`), or its exit status.
fn error_line(log: &Path, status: std::process::ExitStatus) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines()
        .rev()
        .find_map(|l| l.strip_prefix("error: "))
        .map(str::to_string)
        .unwrap_or_else(|| format!("exited with {status} (see {})", log.display()))
}

fn diverged(out: &Path) -> bool {
    dstc_rundir::read::summary(&out.join("summary.json")).is_ok_and(|s| s.status == Status::Diverged)
}

fn spawn(exe: &Path, job: &Job, logs: &Path) -> Result<Child, Failure> {
    let mut cmd = Command::new(exe);
    cmd.args(&job.args);
    let log = log_path(logs, &job.name);
    Child::spawn(cmd, format!("the {} run", job.name), Output::Log(&log), STOP_GRACE)
}

/// Keeps the log of a failed first attempt and clears its run directory for the second.
fn retry(job: &Job, attempt: u32, logs: &Path) -> Result<(), Failure> {
    let (log, kept) = (
        log_path(logs, &job.name),
        logs.join(format!("run-{}.attempt{attempt}.log", job.name)),
    );
    std::fs::rename(&log, &kept).run_context(|| format!("renaming {} to {}", log.display(), kept.display()))?;
    if job.out.exists() {
        std::fs::remove_dir_all(&job.out).run_context(|| format!("removing {}", job.out.display()))?;
    }
    Ok(())
}

/// Runs `jobs` with `exe` (swarm), at most `parallel` at a time, in order; returns one
/// [`Done`] per job.
pub fn run_all(
    exe: &Path,
    jobs: &[Job],
    parallel: usize,
    logs: &Path,
    stop: &AtomicBool,
    pb: &ProgressBar,
) -> Result<Vec<Done>, Failure> {
    let mut done: Vec<Option<Done>> = vec![None; jobs.len()];
    let mut attempts = vec![0u32; jobs.len()];
    let mut children = Children(Vec::new());
    let mut pending: std::collections::VecDeque<usize> = (0..jobs.len()).collect();
    let show = |children: &Children| {
        let names: Vec<&str> = children.0.iter().map(|r| jobs[r.job].name.as_str()).collect();
        pb.set_message(names.join(", "));
    };
    while !pending.is_empty() || !children.0.is_empty() {
        if stop.load(Ordering::SeqCst) {
            return Err(Failure::interrupted("interrupted; no comparison written"));
        }
        while children.0.len() < parallel.max(1) {
            let Some(next) = pending.pop_front() else { break };
            attempts[next] += 1;
            let child = spawn(exe, &jobs[next], logs)?;
            children.0.push(Running { job: next, child });
            show(&children);
        }
        let mut i = 0;
        while i < children.0.len() {
            let Some(exit) = children.0[i].child.try_wait()? else {
                i += 1;
                continue;
            };
            let job = children.0.swap_remove(i).job;
            let Some(ended) = ended(&jobs[job], exit, attempts[job], logs, stop)? else {
                if !stop.load(Ordering::SeqCst) {
                    pending.push_front(job);
                }
                continue;
            };
            done[job] = Some(Done {
                ended,
                wall_s: exit.wall_s,
                attempts: attempts[job],
            });
            pb.inc(1);
            show(&children);
        }
        std::thread::sleep(POLL);
    }
    done.into_iter()
        .zip(jobs)
        .map(|(d, j)| d.ok_or_else(|| Failure::run(format!("the {} run did not finish", j.name))))
        .collect()
}

/// How `job`'s attempt `attempt` ended: None when it is to run again (or Ctrl-C stopped it), an
/// error when it failed for good.
fn ended(job: &Job, exit: Exit, attempt: u32, logs: &Path, stop: &AtomicBool) -> Result<Option<Ended>, Failure> {
    match exit.status.code() {
        Some(0) => Ok(Some(Ended::Completed)),
        Some(1) if job.may_diverge && diverged(&job.out) => Ok(Some(Ended::Diverged)),
        _ if stop.load(Ordering::SeqCst) => Ok(None),
        code if code != Some(2) && !diverged(&job.out) && attempt < MAX_ATTEMPTS => {
            retry(job, attempt, logs)?;
            Ok(None)
        }
        _ => {
            let why = error_line(&log_path(logs, &job.name), exit.status);
            Err(Failure::run(format!("the {} run failed: {why}", job.name)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_line_is_the_childs_last_error() {
        let d = std::env::temp_dir().join(format!("swarm-compare-runs-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let log = d.join("x.log");
        std::fs::write(&log, "warn: something\nerror: diverged: UAV 2 yaw at t = 18.2 s\n").unwrap();
        let st = <std::process::ExitStatus as std::os::unix::process::ExitStatusExt>::from_raw(1 << 8);
        assert_eq!(error_line(&log, st), "diverged: UAV 2 yaw at t = 18.2 s");
        std::fs::write(&log, "").unwrap();
        assert!(error_line(&log, st).contains("exited with"));
        let _ = std::fs::remove_dir_all(&d);
    }

    /// `sh -c SCRIPT` as a job writing into `out`.
    fn sh(name: &str, script: &str, out: &Path) -> Job {
        Job {
            name: name.into(),
            args: vec!["-c".into(), script.into()],
            out: out.to_path_buf(),
            may_diverge: false,
        }
    }

    #[test]
    fn a_transient_failure_is_retried_once_and_a_lasting_one_reported() {
        let d = std::env::temp_dir().join(format!("swarm-compare-retry-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let (mark, out) = (d.join("mark"), d.join("out"));
        let flaky = format!(
            "mkdir -p {o}; if [ -e {m} ]; then exit 0; fi; touch {m}; echo 'error: missed a deadline' >&2; exit 1",
            o = out.display(),
            m = mark.display()
        );
        let sh_exe = Path::new("/bin/sh");
        let stop = AtomicBool::new(false);
        let pb = ProgressBar::hidden();
        let jobs = [sh("ok", "exit 0", &d.join("ok")), sh("flaky", &flaky, &out)];
        let done = run_all(sh_exe, &jobs, 2, &d, &stop, &pb).unwrap();
        assert_eq!((done[0].attempts, done[1].attempts), (1, 2));
        assert!(done.iter().all(|x| x.ended == Ended::Completed));
        assert!(d.join("run-flaky.attempt1.log").exists());
        let always = sh("always", "echo 'error: plant died' >&2; exit 1", &d.join("a"));
        match run_all(sh_exe, &[always], 1, &d, &stop, &pb) {
            Err(f) if !f.is_input() => assert_eq!(f.to_string(), "the always run failed: plant died"),
            other => panic!("{other:?}"),
        }
        let bad = sh("bad", "echo 'error: --out x: exists' >&2; exit 2", &d.join("b"));
        assert!(run_all(sh_exe, &[bad], 1, &d, &stop, &pb).is_err());
        assert!(!d.join("run-bad.attempt1.log").exists(), "bad input is not retried");
        let _ = std::fs::remove_dir_all(&d);
    }
}

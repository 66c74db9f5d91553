//! The multi-process runs of a comparison: each one a child `swarm run` (which itself starts
//! the coordinator, the plant and the agents), a few at a time, with a progress display.
//! On a failure or Ctrl-C every running child is stopped (SIGTERM, which `swarm run` handles
//! by stopping its own processes) and reaped before compare returns.

use std::ffi::OsString;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use dstc_rundir::output::Status;
use indicatif::ProgressBar;

use crate::Failure;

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

struct Running {
    job: usize,
    child: Child,
    started: Instant,
}

/// The running children; stopped and reaped on drop, whatever happened.
struct Children(Vec<Running>);

impl Children {
    fn stop_all(&mut self) {
        for r in &self.0 {
            // SAFETY: kill(2) on our own unreaped child's pid.
            unsafe {
                libc::kill(r.child.id() as i32, libc::SIGTERM);
            }
        }
        let t = Instant::now();
        while !self.0.is_empty() && t.elapsed() < STOP_GRACE {
            self.0
                .retain_mut(|r| !matches!(r.child.try_wait(), Ok(Some(_)) | Err(_)));
            std::thread::sleep(POLL);
        }
        for r in &mut self.0 {
            let _ = r.child.kill();
            let _ = r.child.wait();
        }
        self.0.clear();
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop_all();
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
    let log = File::create(log_path(logs, &job.name))?;
    let mut cmd = Command::new(exe);
    // Own process group: a terminal's Ctrl-C reaches compare only, which then stops each
    // child once, in order.
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    cmd.args(&job.args)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    cmd.spawn()
        .map_err(|e| Failure::run(format!("cannot start the {} run ({}): {e}", job.name, exe.display())))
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
            children.stop_all();
            return Err(Failure::interrupted("interrupted; no comparison written"));
        }
        while children.0.len() < parallel.max(1) {
            let Some(next) = pending.pop_front() else { break };
            attempts[next] += 1;
            children.0.push(Running {
                job: next,
                child: spawn(exe, &jobs[next], logs)?,
                started: Instant::now(),
            });
            show(&children);
        }
        let mut i = 0;
        while i < children.0.len() {
            let Some(status) = children.0[i].child.try_wait()? else {
                i += 1;
                continue;
            };
            let r = children.0.swap_remove(i);
            let job = &jobs[r.job];
            let wall_s = r.started.elapsed().as_secs_f64();
            let ended = match status.code() {
                Some(0) => Ended::Completed,
                Some(1) if job.may_diverge && diverged(&job.out) => Ended::Diverged,
                _ if stop.load(Ordering::SeqCst) => continue,
                code => {
                    let log = log_path(logs, &job.name);
                    if code != Some(2) && !diverged(&job.out) && attempts[r.job] < MAX_ATTEMPTS {
                        let kept = logs.join(format!("run-{}.attempt{}.log", job.name, attempts[r.job]));
                        std::fs::rename(&log, kept)?;
                        if job.out.exists() {
                            std::fs::remove_dir_all(&job.out)?;
                        }
                        pending.push_front(r.job);
                        continue;
                    }
                    let why = error_line(&log, status);
                    children.stop_all();
                    return Err(Failure::run(format!("the {} run failed: {why}", job.name)));
                }
            };
            done[r.job] = Some(Done {
                ended,
                wall_s,
                attempts: attempts[r.job],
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

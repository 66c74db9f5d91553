//! A child process with a deadline: spawned in its own process group, reaped with wait4(2) so
//! its CPU time and peak RSS come back with it, stopped (SIGTERM to the group, then SIGKILL)
//! and reaped when the deadline passes.

use std::io::Read;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::Failure;

/// What wait4(2) reported for a child. It covers the child and every descendant it reaped
/// itself (the kernel folds those into the child's usage), so for `swarm run` and
/// `swarm bench --floor-run` it is the whole process tree.
#[derive(Clone, Copy, Debug, Default)]
pub struct Usage {
    pub user_s: f64,
    pub sys_s: f64,
    /// Largest peak RSS of the child or of any descendant it reaped (KiB).
    pub max_rss_kib: u64,
}

impl Usage {
    pub fn cpu_s(&self) -> f64 {
        self.user_s + self.sys_s
    }
}

/// A child that ended by itself.
#[derive(Debug)]
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
    pub usage: Usage,
    /// Spawn to reap (s).
    pub wall_s: f64,
}

impl Finished {
    /// The last non-empty stderr line (the error line of our binaries), or the exit status.
    pub fn failure_line(&self) -> String {
        self.stderr
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .map(|l| l.trim().to_string())
            .unwrap_or_else(|| format!("exited with {}", self.status))
    }
}

/// Set by the Ctrl-C handler of `swarm bench`: the running child is stopped and reaped.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// How long a stopped group gets between SIGTERM and SIGKILL: `swarm run` itself needs 1.5 s
/// to stop its children the same way.
const GRACE: Duration = Duration::from_secs(5);

/// Runs `cmd` to its end or until `deadline`, capturing stdout and stderr. A child still
/// running at the deadline (or at Ctrl-C) is stopped and reaped, and that is an error naming
/// `what`.
pub fn run(mut cmd: Command, what: &str, deadline: Duration) -> Result<Finished, Failure> {
    // Own process group: a timeout can stop the child (which stops what it started: a run's
    // processes have groups of their own and die with their launcher), and a terminal's
    // Ctrl-C reaches only `swarm bench`.
    cmd.process_group(0)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let t0 = Instant::now();
    let mut child = cmd
        .spawn()
        .map_err(|e| Failure::run(format!("cannot start {what}: {e}")))?;
    let pid = child.id() as libc::pid_t;
    let out = child.stdout.take().map(reader);
    let err = child.stderr.take().map(reader);
    // A blocking wait4 on its own thread, so the deadline is a channel timeout, not a poll
    // loop waking up during the measurement.
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(wait4(pid));
    });
    let reaped = loop {
        // Short slices so Ctrl-C is seen within 0.1 s; ten wake-ups a second cost nothing.
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(r) => break r,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(Failure::run(format!("lost the reaper of {what}")));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        let interrupted = INTERRUPTED.load(Ordering::SeqCst);
        if interrupted || t0.elapsed() > deadline {
            stop_group(pid, libc::SIGTERM);
            if rx.recv_timeout(GRACE).is_err() {
                stop_group(pid, libc::SIGKILL);
                let _ = rx.recv();
            }
            // Whatever the group still holds goes too (children that ignored SIGTERM).
            stop_group(pid, libc::SIGKILL);
            return Err(if interrupted {
                Failure::interrupted(format!("interrupted during {what}"))
            } else {
                Failure::run(format!(
                    "{what} did not finish within {:.1} s; stopped it",
                    deadline.as_secs_f64()
                ))
            });
        }
    };
    let (status, usage) = reaped.map_err(|e| Failure::run(format!("waiting for {what}: {e}")))?;
    let wall_s = t0.elapsed().as_secs_f64();
    let text = |h: Option<std::thread::JoinHandle<Vec<u8>>>| {
        h.and_then(|h| h.join().ok())
            .map(|b| String::from_utf8_lossy(&b).into_owned())
            .unwrap_or_default()
    };
    Ok(Finished {
        status,
        stdout: text(out),
        stderr: text(err),
        usage,
        wall_s,
    })
}

fn reader(mut r: impl Read + Send + 'static) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        let _ = r.read_to_end(&mut buf);
        buf
    })
}

fn stop_group(pgid: libc::pid_t, sig: i32) {
    // SAFETY: kill(2) on the process group we created for our own child; at worst ESRCH.
    unsafe {
        libc::kill(-pgid, sig);
    }
}

type Reaped = std::io::Result<(ExitStatus, Usage)>;

fn wait4(pid: libc::pid_t) -> Reaped {
    loop {
        let mut raw = 0i32;
        // SAFETY: zeroed rusage is a valid value; wait4 on our own unreaped child.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let rc = unsafe { libc::wait4(pid, &mut raw, 0, &mut ru) };
        if rc == pid {
            let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            return Ok((
                ExitStatus::from_raw(raw),
                Usage {
                    user_s: secs(ru.ru_utime),
                    sys_s: secs(ru.ru_stime),
                    max_rss_kib: ru.ru_maxrss.max(0) as u64,
                },
            ));
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

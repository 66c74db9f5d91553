//! The child processes of `swarm bench` and `swarm compare` (each a `swarm` of its own): spawned
//! in a process group of their own, their output captured or written to a log file, reaped with
//! wait4(2) so that their CPU time and peak RSS come back with them, waited for within a
//! deadline that also watches Ctrl-C, and stopped — SIGTERM to the group, SIGKILL after a grace
//! period — and reaped on a deadline, on Ctrl-C, on a failure elsewhere or on drop.
//!
//! The own group: a terminal's Ctrl-C reaches only the parent, which then stops each child once,
//! in order; and stopping the group stops whatever the child started in it (a run's processes
//! have groups of their own and die with their launcher).

use std::fs::File;
use std::io::Read;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Once};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::{Failure, ResultExt};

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

/// How a reaped child ended.
#[derive(Clone, Copy, Debug)]
pub struct Exit {
    pub status: ExitStatus,
    pub usage: Usage,
    /// Spawn to reap (s).
    pub wall_s: f64,
}

/// A child that ended by itself, with what it printed (empty unless captured).
#[derive(Debug)]
pub struct Finished {
    pub exit: Exit,
    pub stdout: String,
    pub stderr: String,
}

/// Where a child's stdout and stderr go.
pub enum Output<'a> {
    /// Read into [`Finished`].
    Capture,
    /// Both appended to this file (created or truncated).
    Log(&'a Path),
}

/// The flag Ctrl-C sets; the handler is installed on the first call. The terminal's SIGINT
/// reaches only this process (its children are in groups of their own), which then stops them.
pub fn ctrl_c() -> &'static AtomicBool {
    static FLAG: AtomicBool = AtomicBool::new(false);
    static HANDLER: Once = Once::new();
    HANDLER.call_once(|| {
        let _ = ctrlc::set_handler(|| FLAG.store(true, Ordering::SeqCst));
    });
    &FLAG
}

/// How often a stop polls the children it is waiting for.
const POLL: Duration = Duration::from_millis(5);
/// How often a bounded wait looks at the deadline and the Ctrl-C flag: ten wake-ups a second
/// cost a measurement nothing, and Ctrl-C is seen within 0.1 s.
const SLICE: Duration = Duration::from_millis(100);

/// A running child, stopped and reaped on drop unless it was reaped already.
pub struct Child {
    what: String,
    pid: libc::pid_t,
    started: Instant,
    reaped: bool,
    /// How long [`Drop`] gives it between SIGTERM and SIGKILL.
    grace: Duration,
    stdout: Option<JoinHandle<Vec<u8>>>,
    stderr: Option<JoinHandle<Vec<u8>>>,
}

impl Child {
    /// Starts `cmd` (stdin closed) as `what` (how errors name it), in a group of its own.
    pub fn spawn(mut cmd: Command, what: impl Into<String>, out: Output, grace: Duration) -> Result<Self, Failure> {
        let what = what.into();
        cmd.process_group(0).stdin(Stdio::null());
        match out {
            Output::Capture => {
                cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
            }
            Output::Log(path) => {
                let log = File::create(path).run_context(|| format!("creating the log {}", path.display()))?;
                let err = log
                    .try_clone()
                    .run_context(|| format!("opening the log {} twice", path.display()))?;
                cmd.stdout(log).stderr(err);
            }
        }
        let started = Instant::now();
        let mut child = cmd
            .spawn()
            .run_context(|| format!("cannot start {what} ({})", cmd.get_program().to_string_lossy()))?;
        Ok(Self {
            what,
            pid: child.id() as libc::pid_t,
            started,
            reaped: false,
            grace,
            stdout: child.stdout.take().map(reader),
            stderr: child.stderr.take().map(reader),
        })
    }

    /// The exit of a child that has ended, reaping it; None while it runs.
    pub fn try_wait(&mut self) -> Result<Option<Exit>, Failure> {
        if self.reaped {
            return Err(Failure::run(format!("{} was reaped already", self.what)));
        }
        let r = wait4(self.pid, libc::WNOHANG).run_context(|| format!("waiting for {}", self.what))?;
        Ok(r.map(|(status, usage)| {
            self.reaped = true;
            self.exit(status, usage)
        }))
    }

    /// Waits for the child to end by itself within `deadline` of its start. At the deadline or
    /// at `stop` (Ctrl-C) it is stopped and reaped, and that is the error (interrupted, or a
    /// run failure naming the deadline).
    pub fn wait_within(mut self, deadline: Duration, stop: &AtomicBool) -> Result<Finished, Failure> {
        // A blocking wait4 on its own thread, so the end is seen at once (the spawn-to-reap
        // time is measured) and the deadline is a channel timeout, not a poll loop.
        let (tx, rx) = mpsc::channel();
        let pid = self.pid;
        std::thread::spawn(move || {
            let _ = tx.send(wait4(pid, 0));
        });
        let reaped = loop {
            match rx.recv_timeout(SLICE) {
                Ok(r) => break r,
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    // The reaper is gone and the child may still run: Drop stops it.
                    return Err(Failure::run(format!("lost the reaper of {}", self.what)));
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            let interrupted = stop.load(Ordering::SeqCst);
            if interrupted || self.started.elapsed() > deadline {
                self.signal(libc::SIGTERM);
                if rx.recv_timeout(self.grace).is_err() {
                    self.signal(libc::SIGKILL);
                    let _ = rx.recv();
                }
                self.after_reap();
                return Err(if interrupted {
                    Failure::interrupted(format!("interrupted during {}", self.what))
                } else {
                    Failure::run(format!(
                        "{} did not finish within {:.1} s; stopped it",
                        self.what,
                        deadline.as_secs_f64()
                    ))
                });
            }
        };
        self.reaped = true;
        let (status, usage) = reaped
            .run_context(|| format!("waiting for {}", self.what))?
            .ok_or_else(|| Failure::run(format!("{} was not reaped", self.what)))?;
        let exit = self.exit(status, usage);
        Ok(Finished {
            exit,
            stdout: text(self.stdout.take()),
            stderr: text(self.stderr.take()),
        })
    }

    fn exit(&self, status: ExitStatus, usage: Usage) -> Exit {
        Exit {
            status,
            usage,
            wall_s: self.started.elapsed().as_secs_f64(),
        }
    }

    /// Sends `sig` to the child's group, unless the child was reaped (its pid may be reused).
    fn signal(&self, sig: i32) {
        if !self.reaped {
            // SAFETY: kill(2) on the process group we created for our own unreaped child; at
            // worst ESRCH.
            unsafe {
                libc::kill(-self.pid, sig);
            }
        }
    }

    /// The leader is reaped: whatever its group still holds (children that ignored SIGTERM)
    /// goes too.
    fn after_reap(&mut self) {
        // SAFETY: as in `signal`; the group outlives its reaped leader only while a member
        // remains, so this reaches nothing else.
        unsafe {
            libc::kill(-self.pid, libc::SIGKILL);
        }
        self.reaped = true;
    }

    /// Blocks until the child ends after a SIGKILL, then clears its group.
    fn kill_and_reap(&mut self) {
        if self.reaped {
            return;
        }
        self.signal(libc::SIGKILL);
        let _ = wait4(self.pid, 0);
        self.after_reap();
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        let grace = self.grace;
        stop_all(std::slice::from_mut(self), grace);
    }
}

/// Stops every child that is still running: SIGTERM to each group at once, up to `grace` for
/// them to end (a `swarm run` stops its own processes then), SIGKILL for the rest; all reaped.
pub fn stop_all(children: &mut [Child], grace: Duration) {
    for c in children.iter() {
        c.signal(libc::SIGTERM);
    }
    let t = Instant::now();
    loop {
        let running = children
            .iter_mut()
            .filter(|c| !c.reaped)
            .map(|c| match wait4(c.pid, libc::WNOHANG) {
                Ok(None) => true,
                // Ended, or not ours to wait for any more: either way nothing to stop.
                Ok(Some(_)) | Err(_) => {
                    c.after_reap();
                    false
                }
            })
            .fold(0, |n, r| n + r as usize);
        if running == 0 || t.elapsed() >= grace {
            break;
        }
        std::thread::sleep(POLL);
    }
    for c in children.iter_mut() {
        c.kill_and_reap();
    }
}

fn reader(mut r: impl Read + Send + 'static) -> JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        let _ = r.read_to_end(&mut buf);
        buf
    })
}

fn text(h: Option<JoinHandle<Vec<u8>>>) -> String {
    h.and_then(|h| h.join().ok())
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default()
}

/// wait4(2) on our own child `pid` with `flags` (0 or WNOHANG): its status and usage once it
/// has ended, None while it runs (WNOHANG).
fn wait4(pid: libc::pid_t, flags: i32) -> std::io::Result<Option<(ExitStatus, Usage)>> {
    loop {
        let mut raw = 0i32;
        // SAFETY: a zeroed rusage is a valid value; wait4 on our own unreaped child.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let rc = unsafe { libc::wait4(pid, &mut raw, flags, &mut ru) };
        if rc == pid {
            let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            let usage = Usage {
                user_s: secs(ru.ru_utime),
                sys_s: secs(ru.ru_stime),
                max_rss_kib: ru.ru_maxrss.max(0) as u64,
            };
            return Ok(Some((ExitStatus::from_raw(raw), usage)));
        }
        if rc == 0 {
            return Ok(None);
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str) -> Command {
        let mut c = Command::new("/bin/sh");
        c.args(["-c", script]);
        c
    }

    const GRACE: Duration = Duration::from_secs(2);

    /// Whether `pid` runs (a zombie that nobody reaped yet does not).
    fn alive(pid: u32) -> bool {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .ok()
            .and_then(|s| s.rsplit_once(") ").map(|(_, rest)| !rest.starts_with('Z')))
            .unwrap_or(false)
    }

    /// Whether `pid` is gone within 5 s (a signal is delivered asynchronously).
    fn ends(pid: u32) -> bool {
        let t = Instant::now();
        while alive(pid) {
            if t.elapsed() > Duration::from_secs(5) {
                return false;
            }
            std::thread::sleep(POLL);
        }
        true
    }

    /// The pid a child wrote into `file`, waiting up to 10 s for it.
    fn pid_in(file: &Path) -> u32 {
        let t = Instant::now();
        loop {
            let text = std::fs::read_to_string(file).unwrap_or_default();
            if let Ok(p) = text.trim().parse() {
                return p;
            }
            assert!(t.elapsed() < Duration::from_secs(10), "no pid in {}", file.display());
            std::thread::sleep(POLL);
        }
    }

    fn scratch(tag: &str) -> std::path::PathBuf {
        crate::testing::scratch(&format!("child-{tag}"))
    }

    #[test]
    fn a_finished_child_returns_its_output_status_and_usage() {
        let c = Child::spawn(
            sh("echo out; echo err >&2; exit 3"),
            "the probe",
            Output::Capture,
            GRACE,
        )
        .unwrap();
        let f = c.wait_within(Duration::from_secs(20), &AtomicBool::new(false)).unwrap();
        assert_eq!(f.exit.status.code(), Some(3));
        assert_eq!((f.stdout.as_str(), f.stderr.as_str()), ("out\n", "err\n"));
        assert!(f.exit.wall_s > 0.0 && f.exit.usage.cpu_s() >= 0.0);
    }

    #[test]
    fn the_deadline_stops_and_reaps_the_whole_group() {
        let d = scratch("deadline");
        let pidfile = d.join("pid");
        let t = Instant::now();
        // The shell's sleep shares its group: it must go too.
        let script = format!("sleep 30 & echo $! > {}; wait", pidfile.display());
        let c = Child::spawn(sh(&script), "the sleeper", Output::Capture, GRACE).unwrap();
        let sleeper = pid_in(&pidfile);
        assert!(alive(sleeper));
        let e = c
            .wait_within(Duration::from_millis(300), &AtomicBool::new(false))
            .unwrap_err();
        assert!(!e.is_input() && !e.is_interrupted());
        assert_eq!(e.to_string(), "the sleeper did not finish within 0.3 s; stopped it");
        assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
        assert!(ends(sleeper), "the group survived");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn ctrl_c_interrupts_a_wait_and_drop_stops_a_child_writing_its_log() {
        let stop = AtomicBool::new(true);
        let c = Child::spawn(sh("sleep 30"), "the sleeper", Output::Capture, GRACE).unwrap();
        let e = c.wait_within(Duration::from_secs(60), &stop).unwrap_err();
        assert!(e.is_interrupted(), "{e}");
        assert_eq!(e.to_string(), "interrupted during the sleeper");

        let d = scratch("log");
        let (log, pidfile) = (d.join("x.log"), d.join("pid"));
        let script = format!("echo started; sleep 30 & echo $! > {}; wait", pidfile.display());
        let mut c = Child::spawn(sh(&script), "the logger", Output::Log(&log), GRACE).unwrap();
        let sleeper = pid_in(&pidfile);
        assert!(c.try_wait().unwrap().is_none());
        drop(c);
        assert!(ends(sleeper), "the group survived");
        assert_eq!(std::fs::read_to_string(&log).unwrap(), "started\n");
        let missing = Child::spawn(sh("true"), "x", Output::Log(&d.join("no/such/dir.log")), GRACE);
        assert!(missing.err().is_some_and(|f| f.to_string().contains("no/such/dir.log")));
        let _ = std::fs::remove_dir_all(&d);
    }
}

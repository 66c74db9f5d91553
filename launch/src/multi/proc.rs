//! The child processes of a run: starting one with its log, signalling it, reaping it with its
//! resource use, and reading the reason it gave for an error exit.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use dstc_node as node;
use dstc_rundir::output::ProcessUsage;

use crate::{Failure, ResultExt};

/// A child process of the run.
pub(crate) struct Proc {
    pub(super) name: String,
    pub(super) child: Child,
    pub(super) status: Option<std::process::ExitStatus>,
    /// When its exit was reaped.
    pub(super) exited_unix_s: f64,
    /// Resource use reported by wait4(2) when it was reaped.
    pub(super) usage: Option<ProcessUsage>,
}

impl Proc {
    /// Reaps the child if it has exited (or waits for it with `block`), recording its resource
    /// use. Uses wait4(2) directly: std's `try_wait` does not return the rusage.
    pub(super) fn reap(&mut self, block: bool) -> std::io::Result<Option<std::process::ExitStatus>> {
        if self.status.is_some() {
            return Ok(self.status);
        }
        let mut raw = 0i32;
        // SAFETY: zeroed rusage is a valid value; wait4 on our own unreaped child pid.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let flags = if block { 0 } else { libc::WNOHANG };
        let pid = unsafe { libc::wait4(self.child.id() as i32, &mut raw, flags, &mut ru) };
        if pid < 0 {
            return Err(std::io::Error::last_os_error());
        }
        if pid == 0 {
            return Ok(None);
        }
        let st = <std::process::ExitStatus as std::os::unix::process::ExitStatusExt>::from_raw(raw);
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        self.usage = Some(ProcessUsage {
            name: self.name.clone(),
            pid: self.child.id(),
            peak_rss_kib: ru.ru_maxrss as u64,
            user_s: secs(ru.ru_utime),
            sys_s: secs(ru.ru_stime),
        });
        self.status = Some(st);
        self.exited_unix_s = node::unix_s();
        Ok(Some(st))
    }

    /// Its stdout, if piped and not taken yet: the caller reads it instead of the supervisor.
    pub(crate) fn take_stdout(&mut self) -> Option<std::process::ChildStdout> {
        self.child.stdout.take()
    }

    /// SIGKILL and reap.
    pub(super) fn kill_and_reap(&mut self) {
        if self.status.is_none() {
            signal(self, libc::SIGKILL);
            let _ = self.reap(true);
        }
    }
}

/// A binary of the workspace: they live next to `swarm`.
pub fn binary(name: &str) -> Result<PathBuf, Failure> {
    let exe = std::env::current_exe().run_context(|| "cannot locate swarm")?;
    let p = exe.with_file_name(name);
    if p.exists() {
        Ok(p)
    } else {
        Err(Failure::run(format!(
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

/// Where a child's stdout goes. Its stdin is always closed: nothing controls a process through
/// its standard streams (the pauses go over iceoryx2, `pause`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stdout {
    /// Into its log, with its stderr.
    Log,
    /// A pipe the caller reads ([`Proc::take_stdout`]): the floor's coordinator prints its
    /// result there.
    Piped,
}

/// Starts `bin args…` as the process `name`, its stderr into `logs/<log_name>.log`.
pub(super) fn spawn(
    name: &str,
    log_name: &str,
    bin: &Path,
    args: &[String],
    logs: &Path,
    stdout: Stdout,
) -> Result<Proc, Failure> {
    let path = logs.join(format!("{log_name}.log"));
    let log = File::create(&path).run_context(|| format!("creating {}", path.display()))?;
    let mut cmd = Command::new(bin);
    // Own process group: a terminal's Ctrl-C reaches only the launcher, which then stops the
    // children with SIGTERM (handled by iceoryx2, so they leave nothing behind).
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    let err = log.try_clone().run_context(|| format!("opening {}", path.display()))?;
    cmd.args(args).stdin(Stdio::null()).stderr(err);
    match stdout {
        Stdout::Log => cmd.stdout(log),
        Stdout::Piped => cmd.stdout(Stdio::piped()),
    };
    let child = cmd
        .spawn()
        .run_context(|| format!("cannot start {name} ({})", bin.display()))?;
    Ok(Proc {
        name: name.into(),
        child,
        status: None,
        exited_unix_s: 0.0,
        usage: None,
    })
}

pub(super) fn signal(p: &Proc, sig: i32) {
    if p.status.is_none() {
        // SAFETY: kill(2) on a child we have not reaped yet, so the pid is still ours.
        unsafe {
            libc::kill(p.child.id() as i32, sig);
        }
    }
}

/// The last `swarm-…` error line of process `name`'s log in the directory `logs`.
pub(crate) fn last_error_line(logs: &Path, name: &str) -> Option<String> {
    let text = std::fs::read_to_string(logs.join(format!("{name}.log"))).ok()?;
    text.lines()
        .rev()
        .find(|l| l.starts_with("swarm-"))
        .map(|l| l.to_string())
}

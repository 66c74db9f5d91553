//! The processes of a run as `/proc` shows them, and [`Proc`], the guard of a spawned one.

use std::fs;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::bin;

/// One line of `/proc/<pid>/stat`, the fields the tests need.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProcStat {
    pub pid: i32,
    pub comm: String,
    pub state: char,
    pub ppid: i32,
    pub starttime: u64,
}

/// Reads `/proc/<pid>/stat`; `None` if the process does not exist.
pub fn proc_stat(pid: i32) -> Option<ProcStat> {
    let text = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let open = text.find('(')?;
    let close = text.rfind(')')?;
    let comm = text[open + 1..close].to_string();
    let rest: Vec<&str> = text[close + 1..].split_whitespace().collect();
    Some(ProcStat {
        pid,
        comm,
        state: rest.first()?.chars().next()?,
        ppid: rest.get(1)?.parse().ok()?,
        starttime: rest.get(19)?.parse().ok()?,
    })
}

/// Every live (not zombie) process whose parent is `ppid`.
pub fn children_of(ppid: i32) -> Vec<ProcStat> {
    let Ok(rd) = fs::read_dir("/proc") else {
        return Vec::new();
    };
    rd.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<i32>().ok())
        .filter_map(proc_stat)
        .filter(|s| s.ppid == ppid && s.state != 'Z')
        .collect()
}

/// True if the process that had this pid and start time still runs (exists and is not a zombie).
pub fn still_running(p: &ProcStat) -> bool {
    match proc_stat(p.pid) {
        Some(s) => s.starttime == p.starttime && s.state != 'Z',
        None => false,
    }
}

/// The command line of a process, one element per argument.
pub fn cmdline(pid: i32) -> Vec<String> {
    fs::read(format!("/proc/{pid}/cmdline"))
        .map(|b| {
            b.split(|&c| c == 0)
                .filter(|s| !s.is_empty())
                .map(|s| String::from_utf8_lossy(s).into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// The value following `--run-id` on a process's command line.
pub fn run_id_of(pid: i32) -> Option<String> {
    flag_of(pid, "--run-id")
}

/// The value after `flag` on a process's command line.
pub fn flag_of(pid: i32, flag: &str) -> Option<String> {
    let args = cmdline(pid);
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1).cloned())
}

/// A spawned process, killed and reaped on drop together with the processes it started.
pub struct Proc {
    pub child: Child,
    pub what: String,
    status: Option<ExitStatus>,
}

impl Proc {
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Polls for exit until `deadline` after now; `None` on timeout (the process still runs).
    pub fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_wait() {
                return Some(s);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Non-blocking exit check.
    pub fn try_wait(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self
                .child
                .try_wait()
                .unwrap_or_else(|e| panic!("wait {}: {e}", self.what));
        }
        self.status
    }

    /// Waits up to `timeout`, killing the process (and failing) if it takes longer.
    pub fn wait_or_kill(&mut self, timeout: Duration) -> ExitStatus {
        match self.wait_for(timeout) {
            Some(s) => s,
            None => {
                self.kill_tree();
                panic!("{} did not exit within {timeout:?}; killed", self.what)
            }
        }
    }

    /// Stops the process and every `swarm-*` process it started, and reaps it: first SIGINT,
    /// so the launcher can stop its children and remove the run's iceoryx2 resources (a
    /// SIGKILLed run leaves them behind), then, after 5 s, SIGKILL for all of them.
    pub fn kill_tree(&mut self) {
        if self.try_wait().is_some() {
            return;
        }
        // SAFETY: kill(2) on our own child, not yet reaped (try_wait above saw it running).
        unsafe {
            libc::kill(self.pid(), libc::SIGINT);
        }
        let end = Instant::now() + Duration::from_secs(5);
        let mut kids = children_of(self.pid());
        while Instant::now() < end {
            if self.try_wait().is_some() {
                break;
            }
            for k in children_of(self.pid()) {
                if !kids.contains(&k) {
                    kids.push(k);
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        if self.status.is_none() {
            let _ = self.child.kill();
        }
        if self.status.is_none() {
            self.status = self.child.wait().ok();
        }
        for k in kids {
            if still_running(&k) && k.comm.starts_with("swarm") {
                // SAFETY: plain kill(2) on a pid we verified is still our (reparented) child
                // by its start time.
                unsafe {
                    libc::kill(k.pid, libc::SIGKILL);
                }
            }
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill_tree();
    }
}

/// Starts `swarm` with `args`, stdout and stderr going to `<log_base>.stdout` / `.stderr`.
pub fn spawn_swarm(args: &[&str], log_base: &Path) -> Proc {
    let out = fs::File::create(log_base.with_extension("stdout")).expect("create stdout log");
    let err = fs::File::create(log_base.with_extension("stderr")).expect("create stderr log");
    let child = Command::new(bin("swarm"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .unwrap_or_else(|e| panic!("spawn swarm {args:?}: {e}"));
    Proc {
        child,
        what: format!("swarm {}", args.join(" ")),
        status: None,
    }
}

//! Helpers for the end-to-end tests.
//!
//! The tests spawn the real release binaries (`swarm`, `swarm-agent`, `swarm-plant`,
//! `swarm-coordinator`) found next to the test executable, and read the run directories they
//! write. Every spawned process is owned by a [`Proc`] guard that kills and reaps it (and the
//! processes it started) when dropped, so a failing test leaves nothing running; every wait has
//! a deadline.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use dstc_rundir::read::TrajectoryReader;
use serde_json::Value;
use sha2::{Digest, Sha256};

/// The four binaries of the workspace the tests drive.
pub const BINARIES: [&str; 4] = ["swarm", "swarm-agent", "swarm-plant", "swarm-coordinator"];

/// The longest any single run may take before the test kills it and fails.
pub const RUN_DEADLINE: Duration = Duration::from_secs(300);

/// The four triggered channels of every UAV.
pub const CHANNELS: [&str; 4] = ["velocity", "roll", "pitch", "yaw"];

/// The directory holding the release binaries: the test executable lives in
/// `target/release/deps/`, the binaries in `target/release/`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    exe.parent()
        .and_then(Path::parent)
        .unwrap_or_else(|| panic!("test executable {} has no grandparent directory", exe.display()))
        .to_path_buf()
}

/// Path of one workspace binary; panics with a clear message if it has not been built.
pub fn bin(name: &str) -> PathBuf {
    let p = bin_dir().join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        p.is_file(),
        "binary `{name}` not found at {} — build with `cargo build --release --workspace` \
         (the end-to-end tests run the real binaries from the same target directory)",
        p.display()
    );
    p
}

/// Panics unless all four binaries are present.
pub fn require_binaries() {
    for b in BINARIES {
        bin(b);
    }
}

/// A per-test scratch directory `temp_dir()/swarm-e2e-<tag>-<pid>`, emptied on creation.
/// Removed on drop when the test passed; kept (and its path printed) when it failed.
pub struct Scratch {
    pub path: PathBuf,
}

impl Scratch {
    pub fn new(tag: &str) -> Scratch {
        let path = std::env::temp_dir().join(format!("swarm-e2e-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&path);
        fs::create_dir_all(&path).unwrap_or_else(|e| panic!("create {}: {e}", path.display()));
        Scratch { path }
    }

    pub fn join(&self, p: &str) -> PathBuf {
        self.path.join(p)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test failed: its files are kept in {}", self.path.display());
        } else {
            let _ = fs::remove_dir_all(&self.path);
        }
    }
}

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

/// Every iceoryx2 file (`iox2` in the path: shared memory in `/dev/shm`, sockets and tags under
/// the iceoryx2 temp directory) a process has open or mapped.
pub fn iox2_files_of(pid: i32) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    if let Ok(maps) = fs::read_to_string(format!("/proc/{pid}/maps")) {
        for line in maps.lines() {
            if let Some(i) = line.find('/') {
                let p = line[i..].trim_end_matches(" (deleted)");
                if p.contains("iox2") {
                    out.insert(PathBuf::from(p));
                }
            }
        }
    }
    if let Ok(rd) = fs::read_dir(format!("/proc/{pid}/fd")) {
        for e in rd.flatten() {
            if let Ok(target) = fs::read_link(e.path()) {
                if target.to_string_lossy().contains("iox2") && target.is_absolute() {
                    out.insert(target);
                }
            }
        }
    }
    out
}

/// Every `/dev/shm` entry whose name contains `needle`.
pub fn shm_entries_containing(needle: &str) -> Vec<String> {
    fs::read_dir("/dev/shm")
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| e.file_name().to_str().map(str::to_string))
                .filter(|n| n.contains(needle))
                .collect()
        })
        .unwrap_or_default()
}

/// The iceoryx2 directories the tests inspect: `/dev/shm` (shared memory) and the iceoryx2
/// roots that hold node and service records: `/dev/shm/iceoryx2`, where the project keeps
/// them, and iceoryx2's default under the temp directory.
pub fn iox2_roots() -> Vec<PathBuf> {
    let mut v = vec![
        PathBuf::from("/dev/shm"),
        PathBuf::from("/dev/shm/iceoryx2"),
        PathBuf::from("/tmp/iceoryx2"),
    ];
    let t = std::env::temp_dir().join("iceoryx2");
    if !v.contains(&t) {
        v.push(t);
    }
    v
}

/// The pids encoded in an iceoryx2 file name. iceoryx2 names its shared memory, sockets and
/// node records after `UniqueSystemId`s (decimal u128: seconds | nanoseconds << 32 | pid << 64 |
/// counter << 96) of the process that created them, so every resource can be traced to its
/// creator's pid.
pub fn iox2_pids_in_name(name: &str) -> Vec<u32> {
    name.split(|c: char| !c.is_ascii_digit())
        .filter(|d| d.len() >= 20)
        .filter_map(|d| d.parse::<u128>().ok())
        .filter(|v| *v >= 1u128 << 64)
        .map(|v| ((v >> 64) & 0xffff_ffff) as u32)
        .collect()
}

/// Every entry under the iceoryx2 directories ([`iox2_roots`]: `/dev/shm`, and the record
/// roots to three levels) created by one of `pids`, by the pid in its name (see
/// [`iox2_pids_in_name`]).
pub fn iox2_entries_of_pids(pids: &BTreeSet<u32>) -> Vec<PathBuf> {
    fn walk(dir: &Path, depth: usize, pids: &BTreeSet<u32>, out: &mut Vec<PathBuf>) {
        let Ok(rd) = fs::read_dir(dir) else { return };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let path = e.path();
            let iox = name.contains("iox2") || dir.to_string_lossy().contains("iceoryx2");
            if iox && iox2_pids_in_name(&name).iter().any(|p| pids.contains(p)) {
                out.push(path.clone());
            }
            if depth > 0 && e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                walk(&path, depth - 1, pids, out);
            }
        }
    }
    let mut out = Vec::new();
    for root in iox2_roots() {
        let depth = if root == Path::new("/dev/shm") { 0 } else { 3 };
        walk(&root, depth, pids, &mut out);
    }
    out.sort();
    out.dedup();
    out
}

/// iceoryx2's service records (`<root>/services/*.service`, one per service, holding its name)
/// that name a service of run `run_id` — e.g. one whose creator died half-way (its record then
/// stays writable and is never removed). Records carry no pid, so they are found by content.
pub fn iox2_service_records_of_run(run_id: &str) -> Vec<PathBuf> {
    let needle = format!("\"{run_id}/");
    let mut out: Vec<PathBuf> = iox2_roots()
        .iter()
        .filter_map(|r| fs::read_dir(r.join("services")).ok())
        .flat_map(|rd| rd.flatten().map(|e| e.path()))
        .filter(|p| fs::read(p).is_ok_and(|b| b.windows(needle.len()).any(|w| w == needle.as_bytes())))
        .collect();
    out.sort();
    out.dedup();
    out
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

/// The result of a finished `swarm run`.
pub struct Run {
    pub out: PathBuf,
    pub args: Vec<String>,
    pub status: ExitStatus,
    pub summary: Value,
}

impl Run {
    /// Context for assertion messages: the command, the exit status, stderr and the tails of
    /// the role logs.
    pub fn context(&self) -> String {
        describe(&self.out, &self.args, Some(self.status))
    }

    pub fn trajectory(&self) -> PathBuf {
        self.out.join("trajectory.csv")
    }

    pub fn triggers(&self) -> PathBuf {
        self.out.join("triggers.csv")
    }
}

/// Tail of a file (last `n` lines), or a note that it cannot be read.
pub fn tail(path: &Path, n: usize) -> String {
    match fs::read_to_string(path) {
        Ok(t) => {
            let lines: Vec<&str> = t.lines().collect();
            lines[lines.len().saturating_sub(n)..].join("\n")
        }
        Err(e) => format!("<cannot read {}: {e}>", path.display()),
    }
}

/// Human-readable description of a run for failure messages: the command, the exit status,
/// the launcher's stderr, and the last lines of every `logs/*.log` (in the run directory or a
/// staging directory beside it).
pub fn describe(out: &Path, args: &[String], status: Option<ExitStatus>) -> String {
    let mut s = format!("\n  command: swarm {}\n  exit: {status:?}\n", args.join(" "));
    let base = out.with_extension("launcher");
    s += &format!("  stderr:\n{}\n", indent(&tail(&base.with_extension("stderr"), 20)));
    for d in log_dirs(out) {
        if let Ok(rd) = fs::read_dir(&d) {
            let mut logs: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
            logs.sort();
            for l in logs {
                s += &format!("  {}:\n{}\n", l.display(), indent(&tail(&l, 8)));
            }
        }
    }
    s
}

/// The log directories of a run: `<out>/logs` and those of staging directories beside it
/// (`.<name>.*`, where the launcher writes until the run is complete).
pub fn log_dirs(out: &Path) -> Vec<PathBuf> {
    let mut dirs = vec![out.join("logs")];
    if let (Some(parent), Some(name)) = (out.parent(), out.file_name().and_then(|n| n.to_str())) {
        if let Ok(rd) = fs::read_dir(parent) {
            for e in rd.flatten() {
                if e.file_name().to_string_lossy().starts_with(&format!(".{name}.")) {
                    dirs.push(e.path().join("logs"));
                }
            }
        }
    }
    dirs
}

/// True if the role log `file` (e.g. `coordinator.log`) of the run at `out` contains `needle`.
pub fn log_contains(out: &Path, file: &str, needle: &str) -> bool {
    log_dirs(out).iter().any(|d| {
        fs::read_to_string(d.join(file))
            .map(|t| t.contains(needle))
            .unwrap_or(false)
    })
}

fn indent(t: &str) -> String {
    t.lines().map(|l| format!("    {l}\n")).collect()
}

/// Runs `swarm run <args> --quiet --out <out>` to completion (deadline [`RUN_DEADLINE`]),
/// asserts it exited 0 and returns it with its parsed summary.
pub fn swarm_run(out: &Path, args: &[&str]) -> Run {
    let mut p = spawn_run(out, args);
    let status = p.wait_or_kill(RUN_DEADLINE);
    finish_run(out, args, status)
}

/// Spawns `swarm run <args> --quiet --out <out>` without waiting.
pub fn spawn_run(out: &Path, args: &[&str]) -> Proc {
    let full = full_args(out, args);
    let refs: Vec<&str> = full.iter().map(String::as_str).collect();
    spawn_swarm(&refs, &out.with_extension("launcher"))
}

/// The full argument list `run <args> --quiet --out <out>` the helpers pass to `swarm`.
pub fn full_args(out: &Path, args: &[&str]) -> Vec<String> {
    let mut full: Vec<String> = vec!["run".into()];
    full.extend(args.iter().map(|a| a.to_string()));
    full.extend(["--quiet".into(), "--out".into(), out.to_string_lossy().into_owned()]);
    full
}

/// Checks a finished run's exit status is 0 and reads its summary.
pub fn finish_run(out: &Path, args: &[&str], status: ExitStatus) -> Run {
    let full = full_args(out, args);
    assert!(
        status.success(),
        "swarm run failed:{}",
        describe(out, &full, Some(status))
    );
    let summary = read_summary(out).unwrap_or_else(|e| panic!("{e}:{}", describe(out, &full, Some(status))));
    Run {
        out: out.to_path_buf(),
        args: full,
        status,
        summary,
    }
}

/// Parses `<out>/summary.json`, after checking it reads as a typed summary (every field and
/// enum as the launcher writes them).
pub fn read_summary(out: &Path) -> Result<Value, String> {
    let p = out.join("summary.json");
    dstc_rundir::read::summary(&p).map_err(|e| e.chain())?;
    let text = fs::read_to_string(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{} is not JSON: {e}", p.display()))
}

/// A JSON value by a `/`-separated path (`"messages/broadcasts_sent"`), panicking with the
/// path if it is missing.
pub fn field<'a>(v: &'a Value, path: &str) -> &'a Value {
    let ptr = format!("/{path}");
    v.pointer(&ptr)
        .unwrap_or_else(|| panic!("summary has no field `{path}`"))
}

/// An unsigned integer field of the summary.
pub fn u64_field(v: &Value, path: &str) -> u64 {
    field(v, path)
        .as_u64()
        .unwrap_or_else(|| panic!("summary field `{path}` is not an unsigned integer"))
}

/// A string field of the summary.
pub fn str_field<'a>(v: &'a Value, path: &str) -> &'a str {
    field(v, path)
        .as_str()
        .unwrap_or_else(|| panic!("summary field `{path}` is not a string"))
}

/// Sum of `triggers` over every UAV and channel in the summary.
pub fn per_uav_trigger_sum(summary: &Value) -> u64 {
    let uavs = field(summary, "uavs").as_array().expect("`uavs` is an array");
    uavs.iter()
        .flat_map(|u| {
            CHANNELS.map(|c| {
                u.pointer(&format!("/channels/{c}/triggers"))
                    .and_then(Value::as_u64)
                    .unwrap_or_else(|| panic!("uav {} has no channels/{c}/triggers", u["id"]))
            })
        })
        .sum()
}

/// SHA-256 (hex) of the 12 state columns of `trajectory.csv` as little-endian f64, row by row,
/// and the number of data rows (read with `dstc_rundir::read`, which checks every row).
pub fn trajectory_hash(path: &Path) -> (String, usize) {
    let rows = TrajectoryReader::open(path).unwrap_or_else(|e| panic!("{}", e.chain()));
    let mut sha = Sha256::new();
    let mut n = 0;
    for row in rows {
        let row = row.unwrap_or_else(|e| panic!("{}", e.chain()));
        for x in row.state.to_array() {
            sha.update(x.to_le_bytes());
        }
        n += 1;
    }
    (sha.finalize().iter().map(|b| format!("{b:02x}")).collect(), n)
}

/// The header and data rows of `triggers.csv`.
pub fn trigger_rows(path: &Path) -> (String, Vec<String>) {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("").to_string();
    (header, lines.map(str::to_string).collect())
}

/// A multiset of rows, for order-independent comparison.
pub fn multiset(rows: &[String]) -> BTreeMap<&str, usize> {
    let mut m = BTreeMap::new();
    for r in rows {
        *m.entry(r.as_str()).or_insert(0) += 1;
    }
    m
}

/// Rows of `a` missing from (or more frequent than in) `b`, at most `limit` of them.
pub fn multiset_minus<'a>(a: &BTreeMap<&'a str, usize>, b: &BTreeMap<&str, usize>, limit: usize) -> Vec<&'a str> {
    a.iter()
        .filter(|(r, n)| b.get(*r).copied().unwrap_or(0) < **n)
        .map(|(r, _)| *r)
        .take(limit)
        .collect()
}

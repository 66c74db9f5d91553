//! Only the run's own processes take part (docs/faults.md, "Who may take part"): copies of a
//! live run's processes — their command lines as `ps` shows them, with or without a secret of
//! their own — are refused with exit 2 and change nothing (not even the files of the run
//! directory they name), and samples published on the run's services without the run's secret
//! are rejected, counted and named in the log, while the run completes with the trajectory it
//! has without them.
//!
//! Every run goes through `swarm run` (its own run id, made by the launcher); every spawned
//! process is killed and reaped if the test fails.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dstc_protocol::msg::{run_tag, ControlsMsg, Header};
use dstc_transport::{Endpoint, Futex, Role, Topic};
use swarm_tests::*;

/// The scenario of both tests: paced, so that there is time to intrude.
const ARGS: [&str; 6] = ["--agents", "4", "--topology", "ring", "--t-end", "3"];

/// The run's processes once all `n + 2` are up: (pid, command line).
fn wait_for_processes(p: &mut Proc, n: usize) -> Vec<(i32, Vec<String>)> {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let all: Vec<_> = children_of(p.pid())
            .into_iter()
            .filter(|c| c.comm.starts_with("swarm-") && still_running(c))
            .map(|c| (c.pid, cmdline(c.pid)))
            .collect();
        if all.len() == n + 2 {
            return all;
        }
        assert!(p.try_wait().is_none(), "{} exited before its processes were up", p.what);
        assert!(Instant::now() < end, "{} processes not up within 60 s", n + 2);
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The trajectory hash of the same scenario in-process: what every multi-process run of it
/// must reproduce.
fn reference_hash(dir: &Scratch) -> String {
    let mut args = vec!["--in-process"];
    args.extend_from_slice(&ARGS);
    let r = swarm_run(&dir.join("reference"), &args);
    str_field(&r.summary, "trajectory_sha256").to_string()
}

/// Runs `cmd` (a copied command line) with `stdin` as its input (`None`: /dev/null) and waits
/// at most 20 s: its exit code and stderr.
fn intrude(cmd: &[String], stdin: Option<&[u8]>) -> (Option<i32>, String) {
    let mut c = Command::new(&cmd[0]);
    c.args(&cmd[1..]).stdout(Stdio::null()).stderr(Stdio::piped());
    c.stdin(if stdin.is_some() { Stdio::piped() } else { Stdio::null() });
    let mut child = c.spawn().unwrap_or_else(|e| panic!("spawn {cmd:?}: {e}"));
    if let (Some(bytes), Some(mut w)) = (stdin, child.stdin.take()) {
        let _ = w.write_all(bytes);
    }
    let end = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break Some(s);
        }
        if Instant::now() > end {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut e, &mut err);
    }
    (status.and_then(|s| s.code()), err)
}

/// The value after `flag` in a command line.
fn flag(cmd: &[String], f: &str) -> String {
    let i = cmd
        .iter()
        .position(|a| a == f)
        .unwrap_or_else(|| panic!("no {f} in {cmd:?}"));
    cmd[i + 1].clone()
}

/// A paced run of [`ARGS`] into `dir/run`, its processes up, with the in-process reference hash.
struct Live {
    p: Proc,
    out: PathBuf,
    args: Vec<&'static str>,
    procs: Vec<(i32, Vec<String>)>,
    reference: String,
}

/// The run of [`Live`] in `dir`.
fn live_run(dir: &Scratch) -> Live {
    require_binaries();
    let reference = reference_hash(dir);
    let out = dir.join("run");
    let mut args = ARGS.to_vec();
    args.extend(["--realtime", "1"]);
    let mut p = spawn_run(&out, &args);
    let procs = wait_for_processes(&mut p, 4);
    Live {
        p,
        out,
        args,
        procs,
        reference,
    }
}

impl Live {
    /// The command line of the run's plant.
    fn plant(&self) -> Vec<String> {
        self.procs
            .iter()
            .find(|(_, c)| c[0].ends_with("swarm-plant"))
            .expect("a plant")
            .1
            .clone()
    }

    /// Waits for the run to end: it must complete with no fault and the in-process
    /// trajectory.
    fn finish(mut self) -> Run {
        let status = self.p.wait_or_kill(Duration::from_secs(120));
        let run = finish_run(&self.out, &self.args, status);
        let faults = field(&run.summary, "faults").as_array().map_or(0, Vec::len);
        assert_eq!(
            (str_field(&run.summary, "status"), faults),
            ("completed", 0),
            "{}",
            run.context()
        );
        assert_eq!(
            str_field(&run.summary, "trajectory_sha256"),
            self.reference,
            "the trajectory moved:{}",
            run.context()
        );
        run
    }
}

/// Copies of the coordinator, the plant and two agents of a live run, each started as `ps`
/// shows it (stdin not a pipe), without the flag that reads a secret, and with a wrong secret
/// on a pipe: every copy exits 2 naming why, and the run completes with the in-process
/// trajectory — the copies touched none of the files of the directory they were given.
#[test]
fn copies_of_a_live_runs_processes_are_refused_and_change_nothing() {
    let dir = Scratch::new("intruders-copies");
    let mut live = live_run(&dir);
    std::thread::sleep(Duration::from_millis(500));
    let procs = &live.procs;
    let pick = |name: &str, id: Option<&str>| {
        procs
            .iter()
            .find(|(_, c)| c[0].ends_with(name) && id.is_none_or(|id| flag(c, "--id") == id))
            .unwrap_or_else(|| panic!("no {name} {id:?} in {procs:?}"))
            .1
            .clone()
    };
    let victims = [
        pick("swarm-coordinator", None),
        pick("swarm-plant", None),
        pick("swarm-agent", Some("2")),
        pick("swarm-agent", Some("3")),
    ];
    let started = Instant::now();
    for cmd in &victims {
        assert!(cmd.iter().any(|a| a == "--secret-on-stdin"), "{cmd:?}");
        assert!(
            !cmd.iter()
                .any(|a| a.len() >= 32 && a.chars().all(|c| c.is_ascii_hexdigit())),
            "a secret on the command line: {cmd:?}"
        );
        let without: Vec<String> = cmd.iter().filter(|a| *a != "--secret-on-stdin").cloned().collect();
        for (what, cmd, stdin, needle) in [
            ("as copied", cmd.clone(), None, "stdin is not a pipe"),
            ("without a secret", without, None, "refused"),
            ("with a wrong secret", cmd.clone(), Some(&[7u8; 16][..]), "refused"),
        ] {
            let (code, err) = intrude(&cmd, stdin);
            assert_eq!(code, Some(2), "{} {what}: exit {code:?}, stderr {err}", cmd[0]);
            assert!(err.contains(needle), "{} {what}: {err}", cmd[0]);
            // Its log line (stderr is its log) and then the reason, named by the process.
            let last = err.trim().lines().last().unwrap_or_default();
            let name = Path::new(&cmd[0])
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or_default();
            assert!(
                last.starts_with(name) && last.contains(needle),
                "{} {what}: {err}",
                cmd[0]
            );
        }
    }
    assert!(
        live.p.try_wait().is_none(),
        "the run ended while its processes were copied ({:?} after they were up)",
        started.elapsed()
    );
    live.finish();
}

/// Waits (at most 60 s) for the coordinator of the run whose plant has command line `plant` to
/// have counted every process's ports (`logs/.started`).
fn wait_until_started(plant: &[String]) {
    let started = Path::new(&flag(plant, "--dir")).join("logs/.started");
    let end = Instant::now() + Duration::from_secs(60);
    while !started.exists() {
        assert!(Instant::now() < end, "{} not written within 60 s", started.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The transport configuration of the live run whose plant has command line `plant`.
fn transport_of(plant: &[String]) -> dstc_transport::TransportConfig {
    let scenario = PathBuf::from(flag(plant, "--scenario"));
    let r = dstc_core::scenario::Scenario::load(Path::new(&scenario))
        .and_then(|s| s.resolve())
        .unwrap_or_else(|e| panic!("{}: {e}", scenario.display()));
    let per = flag(plant, "--agents-per-process")
        .parse()
        .expect("--agents-per-process");
    let mut cfg = dstc_node::transport_config(&flag(plant, "--run-id"), &r, per);
    cfg.handle_signals = false;
    cfg
}

/// A program that knows a live run's id (and its transport limits) but not its secret opens a
/// publisher on the run's controls and sends controls for agent 2, tagged as a run without a
/// secret: the plant rejects every one, counts it in `messages.rejected`, says so in its log,
/// and the run completes with the in-process trajectory.
#[test]
fn samples_without_the_runs_secret_are_rejected_and_counted() {
    let dir = Scratch::new("intruders-samples");
    let live = live_run(&dir);
    let plant = live.plant();
    let cfg = transport_of(&plant);
    let run_id = flag(&plant, "--run-id");
    // Once the coordinator has counted every process's ports, the plant's subscriber exists and
    // every sample published from here on reaches it.
    wait_until_started(&plant);
    let sent = {
        let ep = Endpoint::<Futex>::open_as(&cfg, Role::Agent(1000)).expect("the intruder node");
        let mut controls = ep
            .publisher(Topic::Controls)
            .expect("a publisher on the run's controls");
        let mut buf = vec![0u8; controls.max_len()];
        let mut sent = 0;
        for step in 0..20u64 {
            let m = ControlsMsg {
                header: Header {
                    run: run_tag(&run_id, &[]),
                    step,
                    sender: 2,
                },
                controls: Default::default(),
                telemetry: Default::default(),
                violation: None,
            };
            let n = m.encode(&mut buf).expect("encode");
            controls.send(&buf[..n]).expect("send");
            sent += 1;
            std::thread::sleep(Duration::from_millis(25));
        }
        // The plant drains its controls every step: give it a few before the publisher goes.
        std::thread::sleep(Duration::from_millis(200));
        sent
    };
    let run = live.finish();
    let rejected = u64_field(&run.summary, "messages/rejected");
    assert!(
        rejected >= sent,
        "{rejected} rejected of {sent} foreign samples:{}",
        run.context()
    );
    assert!(
        log_contains(&run.out, "plant.log", "without this run's secret"),
        "the plant's log does not name the foreign samples:{}",
        run.context()
    );
}

/// A program that knows a live run's id opens subscribers on the run's states and on agent 1's
/// broadcasts, reads once (which connects it) and then never again: the plant and agent 1 wait
/// for it once, up to their send timeout, then skip it and name it in their logs; the run
/// completes with the in-process trajectory.
#[test]
fn a_subscriber_that_never_reads_is_skipped_and_changes_nothing() {
    let dir = Scratch::new("intruders-reader");
    let live = live_run(&dir);
    let plant = live.plant();
    let cfg = transport_of(&plant);
    // The publishers exist once the coordinator has counted every process's ports; a read
    // before that would connect to none (a connection is set up by a read).
    wait_until_started(&plant);
    let ep = Endpoint::<Futex>::open_as(&cfg, Role::Agent(1000)).expect("the intruder node");
    let mut subs = [Topic::States, Topic::BroadcastFrom(1)].map(|t| ep.subscriber(t).expect("a subscriber"));
    for s in &mut subs {
        s.drain(|_| {}).expect("one read");
    }
    // Hold the subscribers, unread, until the run is over.
    let run = live.finish();
    drop(subs);
    drop(ep);
    assert!(
        log_contains(&run.out, "plant.log", "its samples are discarded from now on"),
        "the plant's log does not name the reader that stopped:{}",
        run.context()
    );
}

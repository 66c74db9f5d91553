//! The supervisor of child processes: what it promises, tried on `/bin/sh` children.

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

/// The exit of `c` once it ends by itself, polling up to 10 s.
fn ended(c: &mut Child) -> Exit {
    let t = Instant::now();
    loop {
        if let Some(e) = c.try_wait().unwrap() {
            return e;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "{} did not end", c.what);
        std::thread::sleep(POLL);
    }
}

#[test]
fn pipes_carry_a_ping_pong_and_their_close_ends_the_child() {
    let mut c = Child::spawn(Command::new("cat"), "the echo", Output::Pipes, GRACE).unwrap();
    let (mut to, mut from) = c.take_pipes().unwrap();
    assert!(c.take_pipes().is_none(), "the pipes are taken once");
    let mut b = [7u8; 1];
    for i in 0..10u8 {
        b[0] = i;
        std::io::Write::write_all(&mut to, &b).unwrap();
        from.read_exact(&mut b).unwrap();
        assert_eq!(b[0], i);
    }
    drop((to, from));
    assert_eq!(ended(&mut c).status.code(), Some(0));
}

#[test]
fn captured_stdout_beside_a_log_and_a_kill_now_reaps_with_the_signal() {
    let d = scratch("split");
    let log = d.join("c.log");
    let mut c = Child::spawn(
        sh("echo out; echo err >&2"),
        "the splitter",
        Output::CaptureStdout(&log),
        GRACE,
    )
    .unwrap();
    assert_eq!(ended(&mut c).status.code(), Some(0));
    assert_eq!(c.printed(), ("out\n".to_string(), String::new()));
    assert_eq!(std::fs::read_to_string(&log).unwrap(), "err\n");

    let mut c = Child::spawn(sh("exec sleep 30"), "the victim", Output::Log(&log), GRACE).unwrap();
    let pid = c.pid();
    assert!(alive(pid));
    let exit = c.kill_now().unwrap().expect("reaped by the kill");
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&exit.status),
        Some(libc::SIGKILL)
    );
    assert!(!alive(pid));
    assert!(c.kill_now().unwrap().is_none(), "a reaped child is not killed twice");
    let again = c.try_wait().unwrap_err().to_string();
    assert_eq!(again, "the victim was reaped already");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn stop_all_stops_every_running_child_and_skips_the_reaped() {
    let mut done = Child::spawn(sh("true"), "the quick", Output::Capture, GRACE).unwrap();
    ended(&mut done);
    let mut kids = vec![done];
    for i in 0..3 {
        kids.push(Child::spawn(sh("exec sleep 30"), format!("sleeper {i}"), Output::Capture, GRACE).unwrap());
    }
    let pids: Vec<u32> = kids[1..].iter().map(Child::pid).collect();
    let t = Instant::now();
    stop_all(kids.iter_mut(), GRACE);
    assert!(t.elapsed() < GRACE, "SIGTERM was enough: {:?}", t.elapsed());
    assert!(kids.iter().all(|c| c.reaped));
    assert!(pids.iter().all(|p| !alive(*p)));
}

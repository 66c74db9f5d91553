//! The multi-process run is the in-process run, bit for bit: same trajectory hash, same
//! broadcasts, and its message counters agree with each other and with its own files.
//!
//! Each test runs one scenario both ways and checks every property, reporting all that fail.

use swarm_tests::*;

/// Runs `args` multi-process and in-process and checks:
/// 1. modes and status; `trajectory_sha256` equal in both modes ([`modes_and_bits`]);
/// 2. broadcasts_sent == broadcasts_received_by_coordinator == rows of triggers.csv ==
///    in-process broadcasts_sent == sum of per-UAV per-channel triggers; controls ==
///    (steps+1)*agents; states == steps+1; triggers.csv equal as a multiset of rows ([`counts`]);
/// 3. `trajectory_sha256` recomputed from trajectory.csv equals the summary's;
/// 4. trajectory.csv byte for byte the in-process one (whether the plant formats its rows in
///    the loop or after it: `--trajectory-writes`), and no spool left (3 and 4: [`files`]).
fn check_identity(tag: &str, args: &[&str], agents: u64) {
    require_binaries();
    let dir = Scratch::new(tag);
    let mp = swarm_run(&dir.join("multi"), args);
    let mut ip_args = vec!["--in-process"];
    ip_args.extend_from_slice(args);
    let ip = swarm_run(&dir.join("in"), &ip_args);
    let mut fails = Fails::default();
    modes_and_bits(&mut fails, &mp.summary, &ip.summary, agents);
    counts(&mut fails, &mp, &ip, agents);
    files(&mut fails, &mp, &ip, agents);
    assert!(
        fails.0.is_empty(),
        "{} check(s) failed:\n - {}\n{}",
        fails.0.len(),
        fails.0.join("\n - "),
        mp.context()
    );
}

/// The checks that failed, one sentence each.
#[derive(Default)]
struct Fails(Vec<String>);

impl Fails {
    fn check(&mut self, ok: bool, what: String) {
        if !ok {
            self.0.push(what);
        }
    }
}

/// 1. Modes, status, bit-identity of the summaries `m` (multi-process) and `i` (in-process).
fn modes_and_bits(f: &mut Fails, m: &serde_json::Value, i: &serde_json::Value, agents: u64) {
    for (mode, s) in [("multi-process", m), ("in-process", i)] {
        f.check(
            str_field(s, "mode") == mode,
            format!("{mode} mode field is {:?}", s["mode"]),
        );
        f.check(
            str_field(s, "status") == "completed",
            format!("{mode} status is {:?}", s["status"]),
        );
    }
    let m_sha = str_field(m, "trajectory_sha256");
    let i_sha = str_field(i, "trajectory_sha256");
    f.check(
        m_sha == i_sha,
        format!("trajectory_sha256 differs: multi-process {m_sha} vs in-process {i_sha}"),
    );
    f.check(
        u64_field(m, "agents") == agents,
        format!("multi-process agents = {}, expected {agents}", m["agents"]),
    );
    f.check(
        m["steps"] == i["steps"],
        format!(
            "steps differ: multi-process {} vs in-process {}",
            m["steps"], i["steps"]
        ),
    );
    f.check(
        m["constraints_held"] == i["constraints_held"],
        format!(
            "constraints_held differs: {} vs {}",
            m["constraints_held"], i["constraints_held"]
        ),
    );
    f.check(
        m["uavs"] == i["uavs"],
        "per-UAV summaries (alive, channel counts and metrics) differ between the modes".to_string(),
    );
    // Injected faults: their records and counters (absent without them) are the same.
    f.check(
        m["faults"] == i["faults"],
        format!("faults differ: {} vs {}", m["faults"], i["faults"]),
    );
    for c in ["link_dropped", "sensor_rejected", "stale_neighbour_steps"] {
        f.check(
            m["messages"][c] == i["messages"][c],
            format!("messages.{c} differs: {} vs {}", m["messages"][c], i["messages"][c]),
        );
    }
}

/// 2. The counts agree three ways and with the in-process run.
fn counts(f: &mut Fails, mp: &Run, ip: &Run, agents: u64) {
    let (m, i) = (&mp.summary, &ip.summary);
    let steps = u64_field(m, "steps");
    let sent = u64_field(m, "messages/broadcasts_sent");
    let received = u64_field(m, "messages/broadcasts_received_by_coordinator");
    let (m_header, m_rows) = trigger_rows(&mp.triggers());
    let (i_header, i_rows) = trigger_rows(&ip.triggers());
    let ip_sent = u64_field(i, "messages/broadcasts_sent");
    let per_uav = per_uav_trigger_sum(m);
    f.check(
        m_header == "step,t,uav,channel,value",
        format!("multi-process triggers.csv header is {m_header:?}"),
    );
    f.check(
        m_header == i_header,
        format!("triggers.csv headers differ: {m_header:?} vs {i_header:?}"),
    );
    f.check(
        sent == received && sent == m_rows.len() as u64 && sent == ip_sent && sent == per_uav,
        format!(
            "broadcast counts disagree: broadcasts_sent {sent}, broadcasts_received_by_coordinator {received}, \
             triggers.csv rows {}, in-process broadcasts_sent {ip_sent}, sum of per-UAV triggers {per_uav}",
            m_rows.len()
        ),
    );
    f.check(
        i_rows.len() as u64 == ip_sent,
        format!(
            "in-process triggers.csv has {} rows but broadcasts_sent is {ip_sent}",
            i_rows.len()
        ),
    );
    let controls = u64_field(m, "messages/controls");
    f.check(
        controls == (steps + 1) * agents,
        format!(
            "controls = {controls}, expected (steps+1)*agents = {}",
            (steps + 1) * agents
        ),
    );
    let states = u64_field(m, "messages/states");
    f.check(
        states == steps + 1,
        format!("states = {states}, expected steps+1 = {}", steps + 1),
    );
    let (ms, is) = (multiset(&m_rows), multiset(&i_rows));
    if ms != is {
        f.check(
            false,
            format!(
                "triggers.csv rows differ between the modes; only multi-process: {:?}; only in-process: {:?}",
                multiset_minus(&ms, &is, 5),
                multiset_minus(&is, &ms, 5)
            ),
        );
    }
    f.check(
        m["messages"]["periodic_equivalent"] == i["messages"]["periodic_equivalent"],
        format!(
            "periodic_equivalent differs: {} vs {}",
            m["messages"]["periodic_equivalent"], i["messages"]["periodic_equivalent"]
        ),
    );
}

/// 3. The hash is the hash of the file; 4. the file is the in-process one.
fn files(f: &mut Fails, mp: &Run, ip: &Run, agents: u64) {
    let m = &mp.summary;
    let (m_sha, steps) = (str_field(m, "trajectory_sha256"), u64_field(m, "steps"));
    // 3. The hash is the hash of the file.
    let (csv_sha, rows) = trajectory_hash(&mp.trajectory());
    f.check(
        csv_sha == m_sha,
        format!("trajectory_sha256 {m_sha} but trajectory.csv hashes to {csv_sha}"),
    );
    f.check(
        rows as u64 == (steps + 1) * agents,
        format!(
            "trajectory.csv has {rows} rows, expected (steps+1)*agents = {}",
            (steps + 1) * agents
        ),
    );

    // 4. The same file.
    match first_difference(&mp.trajectory(), &ip.trajectory()) {
        Ok(None) => {}
        Ok(Some(at)) => f.check(
            false,
            format!("trajectory.csv differs between the modes from byte {at}"),
        ),
        Err(e) => f.check(false, format!("comparing trajectory.csv: {e}")),
    }
    f.check(
        !mp.trajectory().with_extension("spool").exists(),
        "the plant's trajectory.spool is left".into(),
    );
}

/// One test per mechanism: the paper scenario (3 UAVs) flown with it, both ways.
macro_rules! paper_with_each_mechanism {
    ($($test:ident: $mechanism:literal),* $(,)?) => {$(
        #[test]
        fn $test() {
            check_identity(concat!("id-", $mechanism), &["--mechanism", $mechanism], 3);
        }
    )*};
}

paper_with_each_mechanism! {
    paper_dstcm_multi_process_equals_in_process: "dstcm",
    paper_detcm_multi_process_equals_in_process: "detcm",
    paper_setcm_multi_process_equals_in_process: "setcm",
    paper_periodic_multi_process_equals_in_process: "periodic",
    paper_none_multi_process_equals_in_process: "none",
}

/// The plant spools the rows and formats them after the last step: the same file.
#[test]
fn paper_dstcm_deferred_trajectory_equals_in_process() {
    check_identity(
        "id-deferred",
        &["--mechanism", "dstcm", "--trajectory-writes", "deferred"],
        3,
    );
}

/// The offset of the first byte where two files differ (None: identical), read in chunks.
fn first_difference(a: &std::path::Path, b: &std::path::Path) -> std::io::Result<Option<u64>> {
    use std::io::Read;
    let (mut fa, mut fb) = (std::fs::File::open(a)?, std::fs::File::open(b)?);
    let (mut ba, mut bb) = (vec![0u8; 1 << 16], vec![0u8; 1 << 16]);
    let mut at = 0u64;
    loop {
        let na = fa.read(&mut ba)?;
        let mut nb = 0;
        while nb < na {
            let got = fb.read(&mut bb[nb..na])?;
            if got == 0 {
                break;
            }
            nb += got;
        }
        if let Some(i) = (0..na.min(nb)).find(|&i| ba[i] != bb[i]) {
            return Ok(Some(at + i as u64));
        }
        if na != nb {
            return Ok(Some(at + na.min(nb) as u64));
        }
        if na == 0 {
            // a is done: b must be too.
            return Ok((fb.read(&mut bb)? != 0).then_some(at));
        }
        at += na as u64;
    }
}

#[test]
fn ring10_multi_process_equals_in_process() {
    check_identity("id-ring10", &["--agents", "10", "--topology", "ring"], 10);
}

#[test]
fn random30_multi_process_equals_in_process() {
    check_identity(
        "id-random30",
        &["--agents", "30", "--topology", "random", "--seed", "1"],
        30,
    );
}

#[test]
fn random30_deferred_trajectory_equals_in_process() {
    check_identity(
        "id-random30-deferred",
        &[
            "--agents",
            "30",
            "--topology",
            "random",
            "--seed",
            "1",
            "--trajectory-writes",
            "deferred",
        ],
        30,
    );
}

/// A broadcast due three steps after it is sent: it is read from its sender's service the step
/// after (the quiet set lets receivers skip senders that sent nothing) and held in the inbox
/// until due, exactly as in-process.
#[test]
fn ring10_three_step_delay_multi_process_equals_in_process() {
    check_identity(
        "id-delay3",
        &["--agents", "10", "--topology", "ring", "--delay", "3"],
        10,
    );
}

/// Injected faults are decided from keyed draws and applied by the same roles in both modes:
/// the same trajectory, and the same fault records and counters (`check_identity` compares
/// them). Link faults at the receivers, with neighbour staleness on.
#[test]
fn link_faults_multi_process_equal_in_process() {
    check_identity(
        "id-links",
        &[
            "--t-end",
            "10",
            "--fault",
            "link-loss:1-2:0.3",
            "--fault",
            "link-cut:1to3@3-6",
            "--fault",
            "link-burst:3to1:0.05,0.3@1",
            "--fault",
            "link-delay:2to1:4@2-8",
            "--stale-after",
            "0.5",
        ],
        3,
    );
}

/// Sensor faults on what the agents see of their own state, a garbage window included (the
/// agent's check rejects it), over a ring of 6 with 2 agents per process.
#[test]
fn sensor_faults_multi_process_equal_in_process() {
    check_identity(
        "id-sensors",
        &[
            "--t-end",
            "8",
            "--agents",
            "6",
            "--topology",
            "ring",
            "--agents-per-process",
            "2",
            "--fault",
            "bias:2:roll=2@1",
            "--fault",
            "noise:3:q=0.3",
            "--fault",
            "frozen:4:yaw@2-2.5",
            "--fault",
            "garbage:5:pitch@3-3.1",
        ],
        6,
    );
}

/// Actuator faults in the plant. Mild ones: the paper's envelopes leave little margin, and a
/// surface stuck for longer (aileron at 0.3° from 2 s) or a tighter saturation (elevator ±2°)
/// makes the run diverge within a second — identically in both modes, but the run would fail.
#[test]
fn actuator_faults_multi_process_equal_in_process() {
    check_identity(
        "id-actuators",
        &[
            "--t-end",
            "8",
            "--fault",
            "stuck:3:aileron=0.5@2-2.02",
            "--fault",
            "saturated:2:elevator=6@1",
            "--fault",
            "thrust-loss:1:0.3@3",
        ],
        3,
    );
}

/// The command known to UAV 1 only: the estimates travel in the broadcasts and every follower
/// tracks its own; both ways give the same flight.
#[test]
fn leader_command_multi_process_equals_in_process() {
    let scenario = format!("{}/../scenarios/leader-command.toml", env!("CARGO_MANIFEST_DIR"));
    check_identity("id-leader", &["--scenario", &scenario, "--t-end", "12"], 8);
}

//! In-process tests: several nodes in one process talk over real iceoryx2 shared memory.
//! Every test uses its own run id (pid + counter), so they run in parallel and never see each
//! other, nor another test binary.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use super::*;

fn run_id(tag: &str) -> String {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    format!(
        "t{}-{}-{tag}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

fn cfg(tag: &str, agents: usize) -> TransportConfig {
    TransportConfig::new(run_id(tag), agents)
}

fn collect(sub: &mut Subscriber) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    sub.drain(|b| out.push(b.to_vec())).expect("drain");
    out
}

/// The plant's states publisher and agent 1's subscriber of a fresh 3-UAV run (the endpoints
/// must outlive the ports).
fn states_link(tag: &str) -> ([Endpoint; 2], Publisher, Subscriber) {
    let cfg = cfg(tag, 3);
    let plant = Endpoint::open(&cfg, Role::Plant).expect("plant");
    let agent = Endpoint::open(&cfg, Role::Agent(1)).expect("agent");
    let sub = agent.subscriber(Topic::States).expect("sub");
    let publ = plant.publisher(Topic::States).expect("pub");
    ([plant, agent], publ, sub)
}

#[test]
fn publish_subscribe_roundtrip_of_bytes() {
    let (_eps, mut publ, mut sub) = states_link("rt");
    assert_eq!(publ.counts().receivers, 1);
    assert_eq!(sub.counts().senders, 1);

    let reached = publ
        .send_with(64, |buf| {
            buf[..5].copy_from_slice(b"hello");
            Ok::<_, std::convert::Infallible>(5)
        })
        .expect("send_with");
    assert_eq!(reached, 1);
    publ.send(&[1, 2, 3]).expect("send");
    publ.send(&[]).expect("send empty");
    assert_eq!(collect(&mut sub), vec![b"hello".to_vec(), vec![1, 2, 3], vec![]]);
    assert!(collect(&mut sub).is_empty());
}

#[test]
fn drain_until_leaves_the_rest_for_the_next_call() {
    let (_eps, mut publ, mut sub) = states_link("until");
    for b in [[1u8], [2], [3]] {
        publ.send(&b).expect("send");
    }
    let mut seen = Vec::new();
    let n = sub
        .drain_until(|b| {
            seen.push(b[0]);
            b[0] == 2
        })
        .expect("drain_until");
    assert_eq!((n, seen), (2, vec![1, 2]));
    assert_eq!(collect(&mut sub), vec![vec![3]]);
    // Nothing matches: it drains everything, like `drain`.
    assert_eq!(sub.drain_until(|_| false).expect("empty"), 0);
}

#[test]
fn postcard_encodes_straight_into_the_sample() {
    let cfg = cfg("pc", 2);
    let ep = Endpoint::open(&cfg, Role::Coordinator).expect("ep");
    let mut sub = ep.subscriber(Topic::Control).expect("sub");
    let mut publ = ep.publisher(Topic::Control).expect("pub");
    let msg: (u64, Vec<f64>) = (7, vec![1.5, -2.0]);
    publ.send_with(publ.max_len(), |buf| {
        postcard::to_slice(&msg, buf).map(|used| used.len())
    })
    .expect("send");
    let mut got = Vec::new();
    sub.drain(|b| got.push(postcard::from_bytes::<(u64, Vec<f64>)>(b).expect("decode")))
        .expect("drain");
    assert_eq!(got, vec![msg]);
}

#[test]
fn too_long_and_failing_encoders_are_errors() {
    let cfg = cfg("err", 2);
    let ep = Endpoint::open(&cfg, Role::Agent(1)).expect("ep");
    let mut publ = ep.publisher(Topic::Broadcast).expect("pub");
    let max = publ.max_len();
    let err = publ.send(&vec![0; max + 1]).unwrap_err();
    assert!(matches!(err, TransportError::MessageTooLong { .. }), "{err}");
    assert!(err.to_string().contains("/broadcast"), "{err}");
    let err = publ.send_with(16, |_| Err::<usize, _>("boom")).unwrap_err();
    assert!(matches!(err, TransportError::Encode { .. }), "{err}");
    // The encoder's error is kept as the source, not folded into the message.
    let source = std::error::Error::source(&err).map(|s| s.to_string());
    assert_eq!(source.as_deref(), Some("boom"), "{err}");
    assert!(!err.to_string().contains("boom"), "{err}");
    let err = publ
        .send_with(16, |_| Ok::<_, std::convert::Infallible>(17))
        .unwrap_err();
    assert!(matches!(err, TransportError::EncodedTooLong { .. }), "{err}");
}

#[test]
fn limits_above_the_iceoryx2_defaults() {
    // iceoryx2 defaults: 2 publishers, 8 subscribers per service; 16 listeners per event.
    let n = 14;
    let cfg = cfg("lim", n);
    let ep = Endpoint::open(&cfg, Role::Coordinator).expect("ep");
    let mut subs: Vec<_> = (0..n).map(|_| ep.subscriber(Topic::Broadcast).expect("sub")).collect();
    let mut pubs: Vec<_> = (0..n).map(|_| ep.publisher(Topic::Broadcast).expect("pub")).collect();
    // one per agent process, plus spare: above the default 16
    let waiters: Vec<_> = (0..18).map(|_| ep.waiter(Wake::Agents).expect("waiter")).collect();
    let notifier = ep.notifier(Wake::Agents).expect("notifier");
    // `slack_steps` steps of traffic without anybody reading: no loss, no error
    for step in 0..cfg.slack_steps {
        for (i, p) in pubs.iter_mut().enumerate() {
            p.send(&[i as u8, step as u8]).expect("send");
        }
    }
    for s in &mut subs {
        assert_eq!(collect(s).len(), n * cfg.slack_steps);
    }
    assert_eq!(notifier.notify().expect("notify"), waiters.len());
}

#[test]
fn waiter_deadline_times_out_accurately() {
    let cfg = cfg("dl", 1);
    let ep = Endpoint::open(&cfg, Role::Coordinator).expect("ep");
    let mut w = ep.waiter(Wake::Coordinator).expect("waiter");
    // iceoryx2's socket-based Listener::timed_wait rounds 1 ms up to ~5-7 ms (4 ms ticks); the
    // futex wait must not.
    // The best of a few tries keeps this robust on a loaded machine.
    let mut best = Duration::MAX;
    for _ in 0..5 {
        let t = Instant::now();
        assert_eq!(w.wait(Duration::from_millis(1)).expect("wait"), WaitOutcome::TimedOut);
        let e = t.elapsed();
        assert!(e >= Duration::from_millis(1), "1 ms wait took {e:?}");
        best = best.min(e);
    }
    assert!(best < Duration::from_micros(3500), "best 1 ms wait took {best:?}");
    let t = Instant::now();
    assert_eq!(w.wait(Duration::from_millis(20)).expect("wait"), WaitOutcome::TimedOut);
    let e = t.elapsed();
    assert!(
        e >= Duration::from_millis(20) && e < Duration::from_millis(120),
        "20 ms wait took {e:?}"
    );
    w.set_policy(WaitPolicy::SpinThenBlock(Duration::from_micros(50)));
    let t = Instant::now();
    assert_eq!(w.wait(Duration::from_millis(5)).expect("wait"), WaitOutcome::TimedOut);
    assert!(t.elapsed() >= Duration::from_millis(5));
}

#[test]
fn notify_wakes_a_waiter() {
    notify_wakes_a_waiter_on::<Futex>("wake");
}

/// The same on iceoryx2's stock service (the floor's `--flavor socket` reference), and a
/// sample across it: the seam's generic code runs on either flavour, and a clean run leaves
/// nothing for `cleanup_run_as` to remove.
#[test]
fn the_stock_service_carries_samples_and_wake_ups_too() {
    notify_wakes_a_waiter_on::<Socket>("wake-socket");
    let cfg = cfg("rt-socket", 3);
    {
        let plant = Endpoint::<Socket>::open_as(&cfg, Role::Plant).expect("plant");
        let agent = Endpoint::<Socket>::open_as(&cfg, Role::Agent(1)).expect("agent");
        let mut sub = agent.subscriber(Topic::States).expect("sub");
        let mut publ = plant.publisher(Topic::States).expect("pub");
        assert_eq!(publ.send(b"states").expect("send"), 1);
        let mut got = vec![];
        sub.drain(|b| got.push(b.to_vec())).expect("drain");
        assert_eq!(got, vec![b"states".to_vec()]);
    }
    assert_eq!(cleanup_run_as::<Socket>(&cfg.run_id).expect("cleanup"), 0);
    assert!(dead_nodes_as::<Socket>(&cfg.run_id).expect("dead").is_empty());
}

fn notify_wakes_a_waiter_on<F: Flavor>(tag: &str) {
    let cfg = cfg(tag, 2);
    let ep = Endpoint::<F>::open_as(&cfg, Role::Plant).expect("ep");
    let mut w = ep.waiter(Wake::Plant).expect("waiter");

    // pending notifications are not lost and are all consumed by one wait
    let n = ep.notifier(Wake::Plant).expect("notifier");
    n.notify().expect("notify");
    n.notify().expect("notify");
    assert_eq!(w.wait(Duration::from_millis(500)).expect("wait"), WaitOutcome::Notified);
    assert_eq!(w.wait(Duration::from_millis(5)).expect("wait"), WaitOutcome::TimedOut);
    // both notifications counted where they were sent; one wait, found pending, and the
    // timeout, where they were received
    assert_eq!(n.sent(), 2);
    let pending = WaitCounts {
        notified: 1,
        pending: 1,
        timed_out: 1,
    };
    assert_eq!(w.counted(), pending);

    // a notification from another node (thread) wakes a blocked waiter
    let cfg2 = cfg.clone();
    let t0 = Instant::now();
    let th = std::thread::spawn(move || {
        let ep = Endpoint::<F>::open_as(&cfg2, Role::Agent(2)).expect("agent ep");
        let n = ep.notifier(Wake::Plant).expect("notifier");
        std::thread::sleep(Duration::from_millis(30));
        n.notify().expect("notify")
    });
    assert_eq!(w.wait(Duration::from_secs(5)).expect("wait"), WaitOutcome::Notified);
    let e = t0.elapsed();
    assert!(e >= Duration::from_millis(25) && e < Duration::from_secs(4), "{e:?}");
    assert_eq!(th.join().expect("thread"), 1);
    // that one slept
    let slept = w.counted().since(pending);
    assert_eq!((slept.notified, slept.pending, slept.timed_out), (1, 0, 0));
}

/// The futex trigger loses no wake-up under the race it must survive: a notification that
/// lands between a waiter's last poll and its sleep. Two nodes play ping-pong for thousands
/// of rounds, one spinning briefly before it sleeps and one sleeping at once, so the
/// notifications hit every phase of the other's wait. A lost one would cost its round the
/// waiter's 50 ms signal-check slice (the wait ends at the slice, finds the notification and
/// returns), so rounds that slow count as lost.
#[test]
fn ping_pong_loses_no_wake_up() {
    const ROUNDS: usize = 3000;
    let cfg = cfg("pingpong", 2);
    let cfg2 = cfg.clone();
    let pong = std::thread::spawn(move || -> usize {
        let ep = Endpoint::open(&cfg2, Role::Plant).expect("plant ep");
        let mut w = ep.waiter(Wake::Plant).expect("plant waiter");
        let n = ep.notifier(Wake::Coordinator).expect("plant notifier");
        w.set_policy(WaitPolicy::SpinThenBlock(Duration::from_micros(3)));
        let mut served = 0;
        while served < ROUNDS {
            match w.wait(Duration::from_secs(5)).expect("wait") {
                WaitOutcome::Notified => {
                    served += 1;
                    n.notify().expect("notify");
                }
                other => panic!("pong round {served}: {other:?}"),
            }
        }
        served
    });
    let ep = Endpoint::open(&cfg, Role::Coordinator).expect("coordinator ep");
    let mut w = ep.waiter(Wake::Coordinator).expect("coordinator waiter");
    let n = ep.notifier(Wake::Plant).expect("coordinator notifier");
    // the other side's listener exists before the first ping
    let t0 = Instant::now();
    while n.counts().receivers < 1 {
        assert!(t0.elapsed() < Duration::from_secs(5), "pong never came up");
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut slow = 0;
    let mut slowest = Duration::ZERO;
    for round in 0..ROUNDS {
        let t = Instant::now();
        n.notify().expect("notify");
        let outcome = w.wait(Duration::from_secs(5)).expect("wait");
        assert_eq!(outcome, WaitOutcome::Notified, "ping round {round}");
        let e = t.elapsed();
        slowest = slowest.max(e);
        if e >= Duration::from_millis(40) {
            slow += 1;
        }
    }
    assert_eq!(pong.join().expect("pong thread"), ROUNDS);
    // A loaded machine may stall a round or two that long; lost wake-ups would stall hundreds.
    assert!(
        slow <= 5,
        "{slow} of {ROUNDS} rounds took ≥ 40 ms (slowest {slowest:?})"
    );
}

#[test]
fn two_run_ids_are_isolated() {
    let (ca, cb) = (cfg("isoA", 2), cfg("isoB", 2));
    let a = Endpoint::open(&ca, Role::Plant).expect("a");
    let b = Endpoint::open(&cb, Role::Plant).expect("b");
    let mut sub_b = b.subscriber(Topic::States).expect("sub b");
    let mut pub_a = a.publisher(Topic::States).expect("pub a");
    let mut w_b = b.waiter(Wake::Coordinator).expect("w b");
    let n_a = a.notifier(Wake::Coordinator).expect("n a");
    assert_eq!(pub_a.send(b"x").expect("send"), 0);
    assert_eq!(n_a.notify().expect("notify"), 0);
    assert!(collect(&mut sub_b).is_empty());
    assert_eq!(
        w_b.wait(Duration::from_millis(10)).expect("wait"),
        WaitOutcome::TimedOut
    );
    assert_eq!(
        live_nodes(&ca.run_id).expect("live"),
        vec![format!("{}/plant", ca.run_id)]
    );
}

#[test]
fn a_stuck_reader_is_waited_for_once_then_skipped_and_nobody_else_loses_a_sample() {
    let mut cfg = cfg("full", 1);
    cfg.send_timeout = Duration::from_millis(50);
    let ep = Endpoint::open(&cfg, Role::Plant).expect("ep");
    let mut stuck = ep.subscriber(Topic::States).expect("sub");
    let mut live = ep.subscriber(Topic::States).expect("sub");
    let mut publ = ep.publisher(Topic::States).expect("pub");
    // A subscriber's side of a connection is set up by its first receive; before that iceoryx2
    // treats it as not connected and drops on overflow (see docs/transport.md).
    assert!(collect(&mut stuck).is_empty());
    assert!(collect(&mut live).is_empty());
    for _ in 0..cfg.slack_steps {
        publ.send(b"s").expect("within slack");
    }
    assert_eq!(collect(&mut live).len(), cfg.slack_steps);
    // The first send past the stuck reader's buffer waits for it, once.
    let t = Instant::now();
    publ.send(b"s").expect("the stuck reader is skipped, not an error");
    let mut got = collect(&mut live).len();
    assert!(t.elapsed() >= Duration::from_millis(50));
    assert!(t.elapsed() < Duration::from_secs(2));
    // From then on it is skipped without a wait: ten sends that each waited would take 500 ms.
    let t = Instant::now();
    for _ in 0..10 {
        publ.send(b"s").expect("skipped");
        got += collect(&mut live).len();
    }
    assert!(t.elapsed() < Duration::from_millis(250), "{:?}", t.elapsed());
    assert_eq!(got, 11, "the reading subscriber got every sample");
    // Nothing was overwritten: the stuck reader still has exactly its first samples.
    assert_eq!(collect(&mut stuck).len(), cfg.slack_steps);
}

#[test]
fn node_inspection_of_a_clean_run() {
    let cfg = cfg("nodes", 2);
    assert!(dead_nodes(&cfg.run_id).expect("dead").is_empty());
    assert_eq!(cleanup_run(&cfg.run_id).expect("cleanup"), 0);
    assert!(live_nodes(&cfg.run_id).expect("live").is_empty());
    {
        let _c = Endpoint::open(&cfg, Role::Coordinator).expect("c");
        let _a = Endpoint::open(&cfg, Role::Agent(2)).expect("a");
        let mut live = live_nodes(&cfg.run_id).expect("live");
        live.sort();
        assert_eq!(
            live,
            vec![format!("{}/agent-2", cfg.run_id), format!("{}/coordinator", cfg.run_id)]
        );
        assert!(dead_nodes(&cfg.run_id).expect("dead").is_empty());
    }
    assert!(live_nodes(&cfg.run_id).expect("live").is_empty());
    assert_eq!(cleanup_run(&cfg.run_id).expect("cleanup"), 0);
}

#[test]
fn service_records_of_a_run_are_swept_and_no_others() {
    let other = cfg("records-other", 2);
    let cfg = cfg("records", 2);
    let dir = super::admin::service_dir();
    let record = |run: &str, tag: &str| {
        let p = dir.join(format!("iox2_{run}-{tag}.service"));
        std::fs::write(&p, format!("service_hash = \"0\"\nservice_name = \"{run}/states\"\n")).expect("write");
        p
    };
    {
        // A live service's real record names the run, and the sweep finds it.
        let ep = Endpoint::open(&cfg, Role::Plant).expect("plant");
        let _p = ep.publisher(Topic::States).expect("pub");
        let named = std::fs::read_dir(&dir)
            .expect("services dir")
            .flatten()
            .filter(|e| {
                std::fs::read_to_string(e.path()).is_ok_and(|t| t.contains(&format!("\"{}/states\"", cfg.run_id)))
            })
            .count();
        assert_eq!(named, 1, "the states service's record");
    }
    // What a creator killed half-way leaves: a record, with no service behind it.
    let mine = record(&cfg.run_id, "left");
    // A run whose id has ours as a suffix, and another run: both stay.
    let suffixed = record(&format!("x{}", cfg.run_id), "left");
    let theirs = record(&other.run_id, "left");
    assert_eq!(sweep_service_records_of(&cfg.run_id), 1);
    assert!(!mine.exists());
    assert!(suffixed.exists() && theirs.exists());
    assert_eq!(sweep_service_records_of(&cfg.run_id), 0);
    assert_eq!(sweep_service_records_of(&other.run_id), 1);
    assert!(!theirs.exists());
    std::fs::remove_file(&suffixed).expect("remove");
    assert_eq!(sweep_service_records_of("not a run id"), 0);
}

#[test]
fn run_ids_and_configs_are_validated() {
    for bad in ["", "a b", "x/y", "iox2_run", &"r".repeat(65)] {
        assert!(validate_run_id(bad).is_err(), "{bad:?}");
        assert!(Endpoint::open(&TransportConfig::new(bad, 1), Role::Plant).is_err());
    }
    assert!(validate_run_id("run-2024.01_a").is_ok());
    assert!(TransportConfig::new("ok", 0).validate().is_err());
    assert_eq!(Role::parse("agent-17"), Some(Role::Agent(17)));
    assert_eq!(Role::parse(&Role::Plant.to_string()), Some(Role::Plant));
    assert_eq!(Role::parse("agent-x"), None);
}

#[test]
fn limits_scale_with_the_number_of_agents() {
    for n in [1usize, 3, 10, 100, 1000] {
        let c = TransportConfig::new("scale", n);
        for t in Topic::ALL {
            let l = c.pubsub_limits(t);
            // one writer, or every agent on the shared topics; every reader's node fits
            assert!(l.max_publishers > 1, "{t:?}");
            assert!(l.max_nodes >= l.max_subscribers.min(n + 3), "{t:?}");
            let per_step = if t == Topic::Control {
                c.control_msgs_per_step
            } else {
                1
            };
            assert!(l.buffer_size >= c.slack_steps * per_step, "{t:?}");
        }
        assert!(c.pubsub_limits(Topic::Controls).max_publishers >= n);
        assert!(c.pubsub_limits(Topic::Control).max_subscribers > n);
        assert!(c.pubsub_limits(Topic::Broadcast).max_subscribers > n);
        assert!(c.pubsub_limits(Topic::States).max_subscribers > n);
        // a sender's broadcast service: its neighbours and the coordinator
        assert!(c.pubsub_limits(Topic::BroadcastFrom(1)).max_subscribers > c.max_degree + 1);
        assert!(c.max_states_len >= 96 * n);
        assert!(c.event_limits(Wake::Agents).max_listeners > n);
        assert!(c.event_limits(Wake::Plant).max_notifiers > n);
        for w in Wake::ALL {
            assert!(c.event_limits(w).max_nodes >= n + 3);
        }
    }
    // K agents per process: the shared topics are sized by processes, broadcasts by degree
    let mut c = TransportConfig::new("grouped", 1000);
    c.agent_processes = 4;
    c.max_degree = 12;
    assert!(c.validate().is_ok());
    assert!(c.pubsub_limits(Topic::States).max_subscribers < 16);
    assert!(c.pubsub_limits(Topic::BroadcastFrom(7)).max_nodes < 24);
    assert!(c.event_limits(Wake::Agents).max_listeners < 16);
    // N = 100 stays around 100 MB of shared memory
    assert!(TransportConfig::new("scale", 100).run_footprint_bytes() < 200 << 20);
}

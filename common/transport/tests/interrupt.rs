//! SIGTERM during start-up (its own test binary: the signal is process-wide state).
//!
//! iceoryx2 0.10 installs its signal handler only on the first termination check, so a
//! SIGTERM between creating a node and the first wait used to kill the process half-way
//! through creating its services, and the half-made files outlived it. `Endpoint::open` now
//! installs the handler first, and every later port opening stops with `Interrupted`.

use dstc_transport::{live_nodes, Endpoint, Role, Topic, TransportConfig, TransportError, Wake};

#[test]
fn sigterm_after_the_node_exists_stops_the_next_port_and_leaves_nothing() {
    let run_id = format!("t{}-sigterm", std::process::id());
    let cfg = TransportConfig::new(run_id.clone(), 3);
    let ep = Endpoint::open(&cfg, Role::Agent(1)).expect("open");

    // Right after the node, before any port or wait: before the fix this killed the test
    // binary, as no handler was installed yet.
    // SAFETY: raise(3) on this thread; the handler only stores the signal number.
    assert_eq!(unsafe { libc::raise(libc::SIGTERM) }, 0);

    assert!(ep.termination_requested());
    // Asked twice: the request is kept, not consumed by the first check.
    assert!(ep.termination_requested());
    for (what, r) in [
        ("subscriber", ep.subscriber(Topic::Control).map(drop)),
        ("publisher", ep.publisher(Topic::Controls).map(drop)),
        ("notifier", ep.notifier(Wake::Plant).map(drop)),
        ("waiter", ep.waiter(Wake::Agents).map(drop)),
    ] {
        match r {
            Err(TransportError::Interrupted { opening }) => {
                assert!(opening.starts_with(&run_id), "{what}: {opening}")
            }
            other => panic!("{what} after SIGTERM: {other:?}"),
        }
    }
    let again = Endpoint::open(&cfg, Role::Plant);
    assert!(
        matches!(again, Err(TransportError::Interrupted { .. })),
        "a second node after SIGTERM: {again:?}"
    );

    assert_eq!(live_nodes(&run_id).expect("list"), vec![format!("{run_id}/agent-1")]);
    drop(ep);
    assert!(live_nodes(&run_id).expect("list").is_empty(), "node left behind");
}

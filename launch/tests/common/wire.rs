//! The encoded sizes of real messages, for the floor's tests: its null samples must be as long
//! as a real run's. Shared by `launch/tests/bench.rs` and `coordinator/tests/floor.rs`, so it
//! uses nothing else of this folder.

/// Encoded bytes of a real control and broadcast of agent 1 and of the states of `n` UAVs at
/// step 1000 in a run tagged `run`, as the drivers put them on the wire.
pub fn real_lens(run: u64, n: usize) -> [usize; 3] {
    use dstc_protocol::msg::{AgentMsg, ControlsMsg, Header, StatesKind, StatesMsg};
    let mut buf = vec![0u8; StatesMsg::max_len(n) + 4096];
    let header = Header {
        run,
        step: 1000,
        sender: 1,
    };
    let control = ControlsMsg {
        header,
        controls: Default::default(),
        telemetry: Default::default(),
        violation: None,
    }
    .encode(&mut buf)
    .unwrap();
    let b = dstc_core::control::Broadcast {
        uav: 1,
        step: 1000,
        mask: 0b0101,
        values: [1.5; 4],
        command: None,
    };
    let broadcast = AgentMsg::broadcast(run, &b).encode(&mut buf).unwrap();
    let states = vec![dstc_core::model::UavState::from_array(&[1.0; 12]); n];
    let quiet = vec![true; n];
    let states = StatesMsg::encode(run, 1000, StatesKind::States, &states, &[], &quiet, &mut buf).unwrap();
    [control, broadcast, states]
}

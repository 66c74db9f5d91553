//! Round trips of every message, and what the decoders refuse.

use super::states::StatesHead;
use super::*;
use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::model::{Controls, UavState};
use proptest::prelude::*;

const EX: Expect = Expect { run: 7, agents: 3 };

#[test]
fn round_trips() {
    let mut buf = [0u8; 4096];
    let c = ControlMsg {
        header: Header {
            run: 7,
            step: 5,
            sender: COORDINATOR,
        },
        command: Command::Step { last: false },
    };
    let n = c.encode(&mut buf).unwrap();
    assert_eq!(ControlMsg::decode(&buf[..n], &EX).unwrap(), c);

    let b = Broadcast {
        uav: 2,
        step: 9,
        mask: 0b1010,
        values: [0.0, 1.5, 0.0, -2.0],
        command: None,
    };
    let n = AgentMsg::broadcast(7, &b).encode(&mut buf).unwrap();
    assert_eq!(AgentMsg::decode(&buf[..n], &EX).unwrap().as_broadcast(), b);

    let u = ControlsMsg {
        header: Header {
            run: 7,
            step: 3,
            sender: 1,
        },
        controls: Controls::default(),
        telemetry: Telemetry::default(),
        violation: None,
    };
    let n = u.encode(&mut buf).unwrap();
    assert_eq!(ControlsMsg::decode(&buf[..n], &EX).unwrap(), u);

    let states: Vec<UavState> = dstc_core::scenario::InitialCondition::paper()
        .iter()
        .map(|i| i.state())
        .collect();
    let n = StatesMsg::encode(7, 4, StatesKind::States, &states, &[], &[], &mut buf).unwrap();
    for id in 1..=3 {
        let (h, s) = StatesMsg::state_of(&buf[..n], &EX, id).unwrap();
        assert_eq!((h.step, s), (4, states[id as usize - 1]));
    }
    assert!(StatesMsg::state_of(&buf[..n], &EX, 4).is_err());
    // No quiet set given: nobody is quiet.
    let bits = StatesMsg::quiet(&buf[..n], &EX).unwrap();
    assert!((1..=3).all(|id| !is_quiet(bits, id)));
}

#[test]
fn quiet_set_round_trips_bit_by_bit() {
    let ex = Expect { run: 7, agents: 19 };
    let states = vec![UavState::from_array(&[1.0; 12]); 19];
    let quiet: Vec<bool> = (0..19).map(|i| i % 3 == 0 || i == 18).collect();
    let mut buf = vec![0u8; StatesMsg::max_len(19)];
    let n = StatesMsg::encode(7, 2, StatesKind::States, &states, &[], &quiet, &mut buf).unwrap();
    // The head, 19 states, then ⌈19/8⌉ = 3 bytes of quiet set.
    assert_eq!(n, encoded_head_len(&buf) + 19 * STATE_BYTES + 3);
    let bits = StatesMsg::quiet(&buf[..n], &ex).unwrap();
    assert_eq!(bits.len(), 3);
    for (i, q) in quiet.iter().enumerate() {
        assert_eq!(is_quiet(bits, i as u32 + 1), *q, "UAV {}", i + 1);
    }
    assert!(!is_quiet(bits, 0) && !is_quiet(bits, 25));
    // States still decode around it; a quiet set of the wrong length is refused.
    assert_eq!(StatesMsg::state_of(&buf[..n], &ex, 19).unwrap().0.step, 2);
    assert!(StatesMsg::encode(7, 2, StatesKind::States, &states, &[], &quiet[1..], &mut buf).is_err());
    // A truncated sample (the quiet set cut off) is rejected, not misread.
    assert!(StatesMsg::head(&buf[..n - 1], &ex).is_err());
    assert!(StatesMsg::quiet(&buf[..n - 1], &ex).is_err());
}

#[test]
fn any_number_of_deaths_round_trips() {
    let ex = Expect { run: 7, agents: 12 };
    let states = vec![UavState::from_array(&[1.0; 12]); 12];
    let quiet: Vec<bool> = (0..12).map(|i| i % 2 == 0).collect();
    let dead: Vec<u32> = vec![12, 1, 5, 6, 7, 8, 9];
    let mut buf = vec![0u8; StatesMsg::max_len(12)];
    let n = StatesMsg::encode(7, 3, StatesKind::States, &states, &dead, &quiet, &mut buf).unwrap();
    let (h, kind, got) = StatesMsg::head(&buf[..n], &ex).unwrap();
    assert_eq!((h.step, kind, got.len()), (3, StatesKind::States, 7));
    assert_eq!(got.iter().collect::<Vec<_>>(), dead);
    // The quiet set and the states are where they were.
    let bits = StatesMsg::quiet(&buf[..n], &ex).unwrap();
    assert!((1..=12).all(|id| is_quiet(bits, id) == quiet[id as usize - 1]));
    assert_eq!(StatesMsg::state_of(&buf[..n], &ex, 12).unwrap().1, states[11]);
    // Every UAV dead at once fits the largest sample.
    let all: Vec<u32> = (1..=12).collect();
    let n_all = StatesMsg::encode(7, 3, StatesKind::States, &states, &all, &quiet, &mut buf).unwrap();
    assert_eq!(n_all, n + 5 * 4);
    assert_eq!(StatesMsg::head(&buf[..n_all], &ex).unwrap().2.len(), 12);
    // A dead id outside the run, or a cut-off list, is rejected.
    let n_bad = StatesMsg::encode(7, 3, StatesKind::States, &states, &[13], &quiet, &mut buf).unwrap();
    assert_eq!(StatesMsg::head(&buf[..n_bad], &ex), Err(MsgError::WrongSender(13)));
    let n = StatesMsg::encode(7, 3, StatesKind::States, &states, &dead, &quiet, &mut buf).unwrap();
    assert!(StatesMsg::head(&buf[..n - 2], &ex).is_err());
}

/// Any number of deaths at one boundary travels in one control sample, handed over as one
/// `Members` per agent; a single `Members` still decodes alone.
#[test]
fn a_membership_sample_carries_any_number_of_deaths() {
    let ex = Expect { run: 7, agents: 200 };
    let mut buf = [0u8; 4096];
    let all: Vec<u32> = (1..=200).rev().collect();
    let n = ControlMsg::encode_members(7, 9, &all, &mut buf).unwrap();
    let mut got = vec![];
    let count = ControlMsg::decode_each(&buf[..n], &ex, |m| {
        assert_eq!((m.header.step, m.header.sender), (9, COORDINATOR));
        let Command::Members { dead } = m.command else {
            panic!("{m:?}")
        };
        got.push(dead);
    })
    .unwrap();
    assert_eq!((count, got), (200, all.clone()));
    assert!(
        ControlMsg::decode(&buf[..n], &ex).is_err(),
        "a batch is not read as one death"
    );
    assert!(ControlMsg::members_per_sample(4096) >= 1000);
    assert!(ControlMsg::encode_members(7, 9, &[], &mut buf).is_err());
    assert!(ControlMsg::encode_members(7, 9, &all, &mut buf[..100]).is_err());

    let one = ControlMsg {
        header: Header {
            run: 7,
            step: 3,
            sender: COORDINATOR,
        },
        command: Command::Members { dead: 2 },
    };
    let n = one.encode(&mut buf).unwrap();
    assert_eq!(ControlMsg::decode(&buf[..n], &ex), Ok(one));
    assert_eq!(ControlMsg::decode_each(&buf[..n], &ex, |m| assert_eq!(m, one)), Ok(1));

    // A cut-off list, a count beyond the run, an id outside it: refused, nothing handed over.
    let n = ControlMsg::encode_members(7, 9, &[1, 2, 3], &mut buf).unwrap();
    let none = |m: ControlMsg| panic!("handed over {m:?}");
    assert!(ControlMsg::decode_each(&buf[..n - 1], &ex, none).is_err());
    assert!(ControlMsg::decode_each(&buf[..n], &Expect { run: 7, agents: 2 }, none).is_err());
    let n = ControlMsg::encode_members(7, 9, &[1, 201], &mut buf).unwrap();
    assert_eq!(
        ControlMsg::decode_each(&buf[..n], &ex, none),
        Err(MsgError::WrongSender(201))
    );
}

fn encoded_head_len(buf: &[u8]) -> usize {
    let (_, rest): (StatesHead, _) = decode(buf).unwrap();
    buf.len() - rest.len()
}

#[test]
fn foreign_and_broken_samples_are_rejected() {
    let mut buf = [0u8; 256];
    let c = ControlMsg {
        header: Header {
            run: 8,
            step: 0,
            sender: COORDINATOR,
        },
        command: Command::Start,
    };
    let n = c.encode(&mut buf).unwrap();
    assert_eq!(ControlMsg::decode(&buf[..n], &EX), Err(MsgError::WrongRun(8)));
    let b = Broadcast {
        uav: 4,
        step: 1,
        mask: 1,
        values: [1.0; 4],
        command: None,
    };
    let n = AgentMsg::broadcast(7, &b).encode(&mut buf).unwrap();
    assert_eq!(AgentMsg::decode(&buf[..n], &EX), Err(MsgError::WrongSender(4)));
    let b = Broadcast {
        uav: 1,
        step: 1,
        mask: 1,
        values: [f64::NAN; 4],
        command: None,
    };
    let n = AgentMsg::broadcast(7, &b).encode(&mut buf).unwrap();
    assert_eq!(AgentMsg::decode(&buf[..n], &EX), Err(MsgError::NonFinite));
    assert!(matches!(AgentMsg::decode(&[0xff, 0xff], &EX), Err(MsgError::Decode(_))));
}

#[test]
fn the_secret_decides_the_run_tag() {
    // Without a secret: FNV-1a of the run id, as runs started by hand have always used.
    assert_eq!(run_tag("", &[]), 0xcbf2_9ce4_8422_2325);
    assert_eq!(run_tag("a", &[]), 0xaf63_dc4c_8601_ec8c);
    let (id, s1, s2) = ("swarm-1-ab", [1u8; 16], [2u8; 16]);
    let tags = [
        run_tag(id, &[]),
        run_tag(id, &s1),
        run_tag(id, &s2),
        run_tag("swarm-1-ac", &s1),
    ];
    for (i, a) in tags.iter().enumerate() {
        for b in &tags[i + 1..] {
            assert_ne!(a, b, "{tags:x?}");
        }
    }
    // A sample of the same run id under another secret is another run's.
    let ex = Expect {
        run: run_tag(id, &s1),
        agents: 3,
    };
    let mut buf = [0u8; 64];
    let c = ControlMsg {
        header: Header {
            run: run_tag(id, &s2),
            step: 0,
            sender: COORDINATOR,
        },
        command: Command::Start,
    };
    let n = c.encode(&mut buf).unwrap();
    assert_eq!(
        ControlMsg::decode(&buf[..n], &ex),
        Err(MsgError::WrongRun(run_tag(id, &s2)))
    );
}

proptest! {
    /// No byte string crashes a decoder.
    #[test]
    fn decoders_survive_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = ControlMsg::decode(&bytes, &EX);
        let _ = ControlMsg::decode_each(&bytes, &EX, |_| {});
        let _ = AgentMsg::decode(&bytes, &EX);
        let _ = ControlsMsg::decode(&bytes, &EX);
        let _ = StatesMsg::head(&bytes, &EX);
        let _ = StatesMsg::state_of(&bytes, &EX, 2);
        if let Ok(bits) = StatesMsg::quiet(&bytes, &EX) {
            let _ = is_quiet(bits, 3);
        }
    }
}

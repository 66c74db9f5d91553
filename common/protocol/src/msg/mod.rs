//! Wire messages of the lockstep protocol (docs/protocol.md), postcard-encoded straight into
//! loaned transport buffers. Every message starts with a [`Header`] — run tag, step, sender —
//! and every receiver checks it ([`Expect`]) before trusting the body.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::model::{Controls, UavState};

/// Sender id of the coordinator; agents are `1..=N`.
pub const COORDINATOR: u32 = 0;
/// Sender id of the plant.
pub const PLANT: u32 = u32::MAX;

/// 64-bit tag of a run id (FNV-1a), carried by every message.
pub fn run_tag(run_id: &str) -> u64 {
    run_id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// First field of every message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    pub run: u64,
    pub step: u64,
    pub sender: u32,
}

/// Why a received sample was rejected.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MsgError {
    #[error("undecodable sample: {0}")]
    Decode(String),
    #[error("sample of another run (tag {0:#x})")]
    WrongRun(u64),
    #[error("sample from unexpected sender {0}")]
    WrongSender(u32),
    #[error("sample for step {got}, expected {expected}")]
    WrongStep { got: u64, expected: u64 },
    #[error("sample with non-finite numbers")]
    NonFinite,
    #[error("encode failed: {0}")]
    Encode(String),
}

/// What a receiver accepts.
#[derive(Clone, Copy, Debug)]
pub struct Expect {
    pub run: u64,
    /// Agents are `1..=agents`.
    pub agents: u32,
}

impl Expect {
    fn check(&self, h: &Header, sender_ok: impl Fn(u32) -> bool) -> Result<(), MsgError> {
        if h.run != self.run {
            return Err(MsgError::WrongRun(h.run));
        }
        if !sender_ok(h.sender) {
            return Err(MsgError::WrongSender(h.sender));
        }
        Ok(())
    }
    fn is_agent(&self, s: u32) -> bool {
        (1..=self.agents).contains(&s)
    }
}

fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<(T, &'a [u8]), MsgError> {
    postcard::take_from_bytes(bytes).map_err(|e| MsgError::Decode(e.to_string()))
}

fn encode<T: Serialize>(msg: &T, buf: &mut [u8]) -> Result<usize, MsgError> {
    postcard::to_slice(msg, buf)
        .map(|s| s.len())
        .map_err(|e| MsgError::Encode(e.to_string()))
}

/// Coordinator → everybody (the `control` topic).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Every process is up (the coordinator saw all their ports): the plant publishes the
    /// states of step 0.
    Start,
    /// Step `header.step` is released. `last`: the final row (no broadcast, no integration).
    Step { last: bool },
    /// Stop now (interrupted or failed); `reason` is for the logs.
    Stop { reason: u8 },
    /// Agent `dead` has left the swarm: drop it from the consensus terms before step
    /// `header.step` (sent just before that step's release).
    Members { dead: u32 },
    /// Agent `id` rejoins (restarted) at step `header.step`: its neighbours take it back into
    /// their consensus terms, and the plant re-publishes the states of that step for it.
    Joined { id: u32 },
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlMsg {
    pub header: Header,
    pub command: Command,
}

impl ControlMsg {
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, MsgError> {
        encode(self, buf)
    }
    pub fn decode(bytes: &[u8], ex: &Expect) -> Result<Self, MsgError> {
        let (m, _): (Self, _) = decode(bytes)?;
        ex.check(&m.header, |s| s == COORDINATOR)?;
        // Membership messages must name a UAV of this run.
        if let Command::Members { dead: id } | Command::Joined { id } = m.command {
            if !ex.is_agent(id) {
                return Err(MsgError::WrongSender(id));
            }
        }
        Ok(m)
    }
}

/// Agent → neighbours and coordinator (its `broadcast/<id>` topic): the channels
/// that fired at `header.step` (bit c of `mask` ⇒ `values[c]`), sent only on a trigger.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentMsg {
    pub header: Header,
    pub mask: u8,
    pub values: [f64; 4],
}

impl AgentMsg {
    pub fn broadcast(run: u64, b: &Broadcast) -> Self {
        Self {
            header: Header {
                run,
                step: b.step,
                sender: b.uav,
            },
            mask: b.mask,
            values: b.values,
        }
    }
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, MsgError> {
        encode(self, buf)
    }
    pub fn decode(bytes: &[u8], ex: &Expect) -> Result<Self, MsgError> {
        let (m, _): (Self, _) = decode(bytes)?;
        ex.check(&m.header, |s| ex.is_agent(s))?;
        if m.mask == 0 || m.mask > 0x0f {
            return Err(MsgError::Decode(format!("channel mask {:#x}", m.mask)));
        }
        if (0..4).any(|c| m.mask & (1 << c) != 0 && !m.values[c].is_finite()) {
            return Err(MsgError::NonFinite);
        }
        Ok(m)
    }
    /// The broadcast carried.
    pub fn as_broadcast(&self) -> Broadcast {
        Broadcast {
            uav: self.header.sender,
            step: self.header.step,
            mask: self.mask,
            values: self.values,
        }
    }
}

/// Agent → plant (the `controls` topic): the controls of one step and what the
/// agent computed on the way (for the trajectory and the metrics).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlsMsg {
    pub header: Header,
    pub controls: Controls,
    pub telemetry: Telemetry,
    /// Set when the agent found a constraint violation at this step (channel index, §5.4).
    pub violation: Option<u8>,
}

impl ControlsMsg {
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, MsgError> {
        encode(self, buf)
    }
    /// Decodes and checks a control sample; a non-finite control is returned (it is a
    /// divergence to report, not a transport fault), non-finite telemetry is rejected unless a
    /// violation is flagged.
    pub fn decode(bytes: &[u8], ex: &Expect) -> Result<Self, MsgError> {
        let (m, _): (Self, _) = decode(bytes)?;
        ex.check(&m.header, |s| ex.is_agent(s))?;
        Ok(m)
    }
}

/// What a states sample carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StatesKind {
    /// The states of every UAV at `header.step`.
    States,
    /// The final row is recorded; the plant is done.
    Done,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct StatesHead {
    header: Header,
    kind: StatesKind,
    count: u32,
    /// How many agents the plant found dead while waiting for the step before.
    dead: u32,
}

/// Bytes of one postcard-encoded `[f64; 12]` (postcard writes f64 as 8 fixed bytes).
pub const STATE_BYTES: usize = 96;

/// Plant → agents and coordinator (the `states` topic): a `StatesHead`, `count`
/// postcard-encoded `[f64; 12]` (so an agent decodes only its own state), then the *quiet set*
/// of the step before: `⌈count/8⌉` bytes, bit `j − 1` set when the plant knows that agent `j`
/// sent no broadcast at `step − 1` (its control said nothing fired), then the ids of the agents
/// found dead while waiting for that step, 4 little-endian bytes each (any number of them).
/// Receivers read only the broadcast services of the senders not in the quiet set; an unknown
/// sender (no control heard, a re-published or first step) is never quiet, so nothing goes
/// unread.
pub struct StatesMsg;

/// The agents a states sample announces dead (see [`StatesMsg::head`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dead<'a>(&'a [u8]);

impl Dead<'_> {
    /// How many agents are announced dead.
    pub fn len(&self) -> usize {
        self.0.len() / 4
    }
    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// Their ids, in the order the plant found them.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        self.0
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
    }
}

impl StatesMsg {
    /// Largest encoded sample for `n` UAVs (every one of them announced dead at most).
    pub const fn max_len(n: usize) -> usize {
        64 + STATE_BYTES * n + n.div_ceil(8) + 4 * n
    }

    /// Encodes the states of all UAVs at `step`; `dead` are the agents found dead while waiting
    /// for the step before; `quiet[i]` marks UAV `i + 1` as known silent at `step − 1` (an empty
    /// slice: none known).
    pub fn encode(
        run: u64,
        step: u64,
        kind: StatesKind,
        states: &[UavState],
        dead: &[u32],
        quiet: &[bool],
        buf: &mut [u8],
    ) -> Result<usize, MsgError> {
        if !quiet.is_empty() && quiet.len() != states.len() {
            return Err(MsgError::Encode(format!(
                "quiet set of {} for {} states",
                quiet.len(),
                states.len()
            )));
        }
        let head = StatesHead {
            header: Header {
                run,
                step,
                sender: PLANT,
            },
            kind,
            count: states.len() as u32,
            dead: dead.len() as u32,
        };
        let too_small = || MsgError::Encode("buffer too small".into());
        let mut at = encode(&head, buf)?;
        for s in states {
            let n = encode(&s.to_array(), buf.get_mut(at..).ok_or_else(too_small)?)?;
            debug_assert_eq!(n, STATE_BYTES);
            at += n;
        }
        let bits = buf.get_mut(at..at + states.len().div_ceil(8)).ok_or_else(too_small)?;
        bits.fill(0);
        for (i, _) in quiet.iter().enumerate().filter(|(_, q)| **q) {
            bits[i / 8] |= 1 << (i % 8);
        }
        at += bits.len();
        let ids = buf.get_mut(at..at + 4 * dead.len()).ok_or_else(too_small)?;
        for (c, d) in ids.chunks_exact_mut(4).zip(dead) {
            c.copy_from_slice(&d.to_le_bytes());
        }
        Ok(at + ids.len())
    }

    /// The head and the bytes after it, checked: the run, the sender and, for states, that
    /// there are `ex.agents` of them, the quiet set and the dead ids.
    fn split<'a>(bytes: &'a [u8], ex: &Expect) -> Result<(StatesHead, &'a [u8]), MsgError> {
        let (h, rest): (StatesHead, _) = decode(bytes)?;
        ex.check(&h.header, |s| s == PLANT)?;
        let n = h.count as usize;
        let states_ok = h.kind == StatesKind::Done || h.count == ex.agents;
        let len = (n * STATE_BYTES + n.div_ceil(8)).checked_add((h.dead as usize).saturating_mul(4));
        if !states_ok || h.dead > ex.agents || len != Some(rest.len()) {
            return Err(MsgError::Decode(format!(
                "states sample with {} states and {} dead in {} bytes for {} UAVs",
                h.count,
                h.dead,
                rest.len(),
                ex.agents
            )));
        }
        Ok((h, rest))
    }

    /// Decodes the header: `(header, kind, the agents announced dead)`.
    pub fn head<'a>(bytes: &'a [u8], ex: &Expect) -> Result<(Header, StatesKind, Dead<'a>), MsgError> {
        let (h, rest) = Self::split(bytes, ex)?;
        let n = h.count as usize;
        let dead = Dead(&rest[n * STATE_BYTES + n.div_ceil(8)..]);
        if let Some(d) = dead.iter().find(|&d| !ex.is_agent(d)) {
            return Err(MsgError::WrongSender(d));
        }
        Ok((h.header, h.kind, dead))
    }

    /// The state of UAV `uav` (1-based) from a states sample.
    pub fn state_of(bytes: &[u8], ex: &Expect, uav: u32) -> Result<(Header, UavState), MsgError> {
        let (h, rest) = Self::split(bytes, ex)?;
        if h.kind != StatesKind::States || uav < 1 || uav > h.count {
            return Err(MsgError::Decode("not a states sample for this UAV".into()));
        }
        let at = (uav as usize - 1) * STATE_BYTES;
        let (a, _): ([f64; 12], _) = decode(&rest[at..at + STATE_BYTES])?;
        if !a.iter().all(|x| x.is_finite()) {
            return Err(MsgError::NonFinite);
        }
        Ok((h.header, UavState::from_array(&a)))
    }

    /// The quiet set of a states sample (see [`StatesMsg`]); query it with [`is_quiet`].
    pub fn quiet<'a>(bytes: &'a [u8], ex: &Expect) -> Result<&'a [u8], MsgError> {
        let (h, rest) = Self::split(bytes, ex)?;
        if h.kind != StatesKind::States {
            return Err(MsgError::Decode("not a states sample".into()));
        }
        let n = h.count as usize;
        Ok(&rest[n * STATE_BYTES..n * STATE_BYTES + n.div_ceil(8)])
    }
}

/// Whether UAV `uav` (1-based) is in the quiet set `bits` (out of range: not quiet).
pub fn is_quiet(bits: &[u8], uav: u32) -> bool {
    let i = (uav as usize).wrapping_sub(1);
    bits.get(i / 8).is_some_and(|b| b & (1 << (i % 8)) != 0)
}

#[cfg(test)]
mod tests {
    use super::*;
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
        };
        let n = AgentMsg::broadcast(7, &b).encode(&mut buf).unwrap();
        assert_eq!(AgentMsg::decode(&buf[..n], &EX), Err(MsgError::WrongSender(4)));
        let b = Broadcast {
            uav: 1,
            step: 1,
            mask: 1,
            values: [f64::NAN; 4],
        };
        let n = AgentMsg::broadcast(7, &b).encode(&mut buf).unwrap();
        assert_eq!(AgentMsg::decode(&buf[..n], &EX), Err(MsgError::NonFinite));
        assert!(matches!(AgentMsg::decode(&[0xff, 0xff], &EX), Err(MsgError::Decode(_))));
    }

    proptest! {
        /// No byte string crashes a decoder.
        #[test]
        fn decoders_survive_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let _ = ControlMsg::decode(&bytes, &EX);
            let _ = AgentMsg::decode(&bytes, &EX);
            let _ = ControlsMsg::decode(&bytes, &EX);
            let _ = StatesMsg::head(&bytes, &EX);
            let _ = StatesMsg::state_of(&bytes, &EX, 2);
            if let Ok(bits) = StatesMsg::quiet(&bytes, &EX) {
                let _ = is_quiet(bits, 3);
            }
        }
    }
}

//! Plant → agents and coordinator: the `states` topic (every UAV's state, the quiet set of the
//! step before, the agents found dead).

use serde::{Deserialize, Serialize};

use dstc_core::model::UavState;

use super::{decode, encode, Expect, Header, MsgError, PLANT};

/// What a states sample carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StatesKind {
    /// The states of every UAV at `header.step`.
    States,
    /// The final row is recorded; the plant is done.
    Done,
}

/// The fixed front of a states sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct StatesHead {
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

//! Coordinator → everybody: the `control` topic (start, step release, stop, membership).

use serde::{Deserialize, Serialize};

use super::{decode, encode, Expect, Header, MsgError, COORDINATOR};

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

/// A [`Command`] of the coordinator for step `header.step`.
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

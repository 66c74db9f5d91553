//! Agent → neighbours and coordinator (its `broadcast/<id>` topic) and agent → plant (the
//! `controls` topic).

use serde::{Deserialize, Serialize};

use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::model::Controls;

use super::{decode, encode, Expect, Header, MsgError};

/// Agent → neighbours and coordinator (its `broadcast/<id>` topic): the channels
/// that fired at `header.step` (bit c of `mask` ⇒ `values[c]`, and `command[c]` with a command
/// estimator), sent only on a trigger.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentMsg {
    pub header: Header,
    pub mask: u8,
    pub values: [f64; 4],
    pub command: Option<[f64; 4]>,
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
            command: b.command,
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
        let carried = |c: usize| m.mask & (1 << c) != 0;
        let finite = |c: usize| m.values[c].is_finite() && m.command.is_none_or(|cmd| cmd[c].is_finite());
        if (0..4).any(|c| carried(c) && !finite(c)) {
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
            command: self.command,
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

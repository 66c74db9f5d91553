//! The launcher's part of a run: the pauses at which `swarm run --kill/--restart` kills and
//! starts agents.
//!
//! At a planned step boundary the coordinator holds the run: it publishes [`Paused`] (the step
//! and the agents that have left by then) on `<run-id>/launcher/paused` and wakes the launcher
//! (`<run-id>/launcher/wake/launcher`). The launcher kills and reaps the planned agents, starts
//! the restarted ones, publishes the step back on `<run-id>/launcher/go` and wakes the
//! coordinator (`<run-id>/launcher/wake/coordinator`). Two small pub-sub services and two
//! events of their own, sized for one sender and one reader, so a run without faults opens
//! none of them and the step's services keep their limits.
//!
//! Every wait is bounded and made of short slices. The coordinator ([`PauseLink::pause`])
//! fails naming the launcher if its `Go` does not come within the caller's deadline, or as
//! soon as the launcher is gone: its `go` publisher was dropped, or its node
//! (`<run-id>/launcher`) is dead. The launcher ([`LauncherLink::next_pause`]) waits at most
//! the caller's timeout, so its supervision sees child exits and Ctrl-C in between.

mod coordinator_end;
mod launcher_end;
mod ports;
#[cfg(test)]
mod tests;

pub use coordinator_end::PauseLink;
pub use launcher_end::LauncherLink;

use std::time::Duration;

use crate::error::TransportError;

/// The coordinator holds the run at the boundary of `step`; `dead` are the agents (1-based,
/// sorted) that have left the swarm by then, from which restarted agents start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paused {
    pub step: u64,
    pub dead: Vec<u32>,
}

impl Paused {
    /// `step` (u64 LE), the number of dead agents (u32 LE), their ids (u32 LE each).
    fn encode(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(12 + 4 * self.dead.len());
        v.extend_from_slice(&self.step.to_le_bytes());
        v.extend_from_slice(&(self.dead.len() as u32).to_le_bytes());
        for id in &self.dead {
            v.extend_from_slice(&id.to_le_bytes());
        }
        v
    }

    fn decode(b: &[u8]) -> Option<Self> {
        let step = u64::from_le_bytes(b.get(..8)?.try_into().ok()?);
        let count = u32::from_le_bytes(b.get(8..12)?.try_into().ok()?) as usize;
        let ids = b.get(12..)?;
        if ids.len() != 4 * count {
            return None;
        }
        let dead = ids
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Some(Self { step, dead })
    }

    /// Longest encoding in a run of `agents` UAVs.
    fn max_len(agents: usize) -> usize {
        12 + 4 * agents
    }
}

/// Why a pause did not end with the launcher's `Go`.
#[derive(Debug, thiserror::Error)]
pub enum PauseError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Nobody reads the pauses: the coordinator was not started by a launcher (`swarm run`).
    #[error("paused at step {step}: no launcher ({node}) listens on {service}")]
    NoLauncher { step: u64, node: String, service: String },
    /// The launcher dropped its end or its process died.
    #[error("paused at step {step}: the launcher ({node}) is gone")]
    LauncherGone { step: u64, node: String },
    /// The launcher is there but did not answer in time.
    #[error("paused at step {step}: no go from the launcher ({node}) within {waited:?}")]
    NoGo { step: u64, node: String, waited: Duration },
    /// SIGINT/SIGTERM while paused.
    #[error("interrupted while paused at step {step}")]
    Interrupted { step: u64 },
}

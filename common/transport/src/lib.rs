//! # transport — the narrow seam between the processes and the IPC library
//!
//! Agents, plant and coordinator move opaque byte messages (postcard-encoded, up to a few
//! KiB) on four topics and wake each other with three events. This module is the only place
//! that knows the IPC library (iceoryx2 0.10, shared memory, one machine); nothing in its
//! public API names an iceoryx2 type (but the hidden associated type of the sealed
//! [`Flavor`], which picks the service type of a reference measurement), so another
//! transport (Zenoh) can replace it.
//!
//! * One [`Endpoint`] per process (it owns the iceoryx2 node, named `<run-id>/<role>`).
//! * Topics ([`Topic`]) are publish-subscribe services named `<run-id>/<topic>`; events
//!   ([`Wake`]) are event services named `<run-id>/wake/<target>`. Different run ids never see
//!   each other.
//! * All limits are computed from [`TransportConfig`] (mainly `agents`), identically in every
//!   process; see `docs/transport.md` for the sizing argument. In short: subscriber buffers
//!   hold `slack_steps` steps of traffic, overflow is disabled (a full buffer is never
//!   overwritten silently), and a send that finds a full buffer retries for at most
//!   `send_timeout`, then skips that reader (outside the lockstep: dead, or a foreign
//!   program) for good, naming it in the log — it never blocks forever.
//! * Events wake through a futex word in shared memory, not iceoryx2's default Unix socket
//!   (`futex::SwarmService`): a notification to a listener that is awake, and every poll, is
//!   an atomic, not a system call. [`Waiter::wait`] sleeps on it with an accurate deadline and
//!   drains all pending notifications; optionally it first polls with `sched_yield` for a
//!   bounded time.
//! * A [`Notifier`] counts the notifications it sent ([`Notifier::sent`]), a [`Waiter`] how its
//!   waits ended ([`Waiter::counted`], [`WaitCounts`]): the drivers report their wake-ups per
//!   step from them.
//! * [`dead_nodes`], [`cleanup_run`] and [`live_nodes`] inspect the nodes of one run.
//! * SIGINT/SIGTERM (with `TransportConfig::handle_signals`) are caught from the first
//!   [`Endpoint::open`] on: a later service opening fails with [`TransportError::Interrupted`],
//!   a wait returns [`WaitOutcome::Interrupted`], and nothing is left half-created.
//!
//! A lockstep step, seen from one agent:
//! ```no_run
//! use std::time::Duration;
//! use dstc_transport::*;
//! # fn main() -> Result<(), TransportError> {
//! let cfg = TransportConfig::new("run-42", 3);
//! let ep = Endpoint::open(&cfg, Role::Agent(1))?;
//! let mut control = ep.subscriber(Topic::Control)?;
//! let mut wake = ep.waiter(Wake::Agents)?;
//! let mut controls = ep.publisher(Topic::Controls)?;
//! let plant = ep.notifier(Wake::Plant)?;
//! match wake.wait(Duration::from_secs(2))? {
//!     WaitOutcome::Notified => {
//!         control.drain(|bytes| { /* postcard::from_bytes(bytes) */ let _ = bytes; })?;
//!         controls.send_with(controls.max_len(), |buf| {
//!             buf[..3].copy_from_slice(b"u_1");
//!             Ok::<_, std::convert::Infallible>(3)
//!         })?;
//!         plant.notify()?;
//!     }
//!     WaitOutcome::TimedOut | WaitOutcome::Interrupted => { /* report, exit */ }
//! }
//! # Ok(()) }
//! ```

mod admin;
mod config;
mod error;
mod flavor;
mod futex;
mod ipc;
mod launcher;
mod leftovers;
mod logging;
mod signals;

#[cfg(test)]
mod tests;

pub use admin::{
    cleanup_run, cleanup_run_as, dead_nodes, dead_nodes_as, list_dead_nodes, list_dead_nodes_as, live_node_pids_as,
    live_nodes, remove_dead_nodes_as, sweep_nodes_of, sweep_service_records_of,
};
pub use config::{validate_run_id, TransportConfig, MAX_RUN_ID_LEN};
pub use error::TransportError;
pub use flavor::{Flavor, Futex, Socket};
pub use ipc::{Endpoint, Notifier, Publisher, Subscriber, Waiter, NAMESPACE_VAR};
pub use launcher::{LauncherLink, PauseError, PauseLink, Paused};
pub use leftovers::{remove_leftovers, Leftovers, STALE_AGE};
pub use logging::init_logging;

use std::fmt;

/// Which process an [`Endpoint`] belongs to; it names the node (`<run-id>/agent-7`), so a
/// dead node says who died.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Coordinator,
    Plant,
    /// A UAV agent, 1-based id.
    Agent(u32),
    Launcher,
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Coordinator => f.write_str("coordinator"),
            Role::Plant => f.write_str("plant"),
            Role::Agent(id) => write!(f, "agent-{id}"),
            Role::Launcher => f.write_str("launcher"),
        }
    }
}

impl Role {
    /// Parses the node-name suffix written by [`Role`]'s `Display` (`"agent-7"`, `"plant"`).
    pub fn parse(s: &str) -> Option<Role> {
        match s {
            "coordinator" => Some(Role::Coordinator),
            "plant" => Some(Role::Plant),
            "launcher" => Some(Role::Launcher),
            _ => s.strip_prefix("agent-").and_then(|id| id.parse().ok()).map(Role::Agent),
        }
    }
}

/// The publish-subscribe topics of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// coordinator → everybody: step release, membership, stop.
    Control,
    /// plant → agents (and coordinator): all `N` states of one step in one sample.
    States,
    /// agents → agents + coordinator: one sample per agent per step, only on a trigger.
    Broadcast,
    /// The broadcasts of one agent (1-based id) only, `<run-id>/broadcast/<id>`: each agent
    /// subscribes to its neighbours' alone, so a drain costs O(degree), not O(N).
    BroadcastFrom(u32),
    /// agents → plant: one control sample per agent per step.
    Controls,
}

impl Topic {
    pub const ALL: [Topic; 4] = [Topic::Control, Topic::States, Topic::Broadcast, Topic::Controls];

    /// The last part of the service name.
    pub fn suffix(self) -> &'static str {
        match self {
            Topic::Control => "control",
            Topic::States => "states",
            Topic::Broadcast | Topic::BroadcastFrom(_) => "broadcast",
            Topic::Controls => "controls",
        }
    }

    /// `<run-id>/<suffix>`.
    pub fn service_name(self, run_id: &str) -> String {
        match self {
            Topic::BroadcastFrom(id) => format!("{run_id}/broadcast/{id}"),
            _ => format!("{run_id}/{}", self.suffix()),
        }
    }
}

/// The event services of a run, named after who is woken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Wake {
    /// The coordinator wakes all agents.
    Agents,
    /// Agents wake the plant.
    Plant,
    /// The plant wakes the coordinator.
    Coordinator,
}

impl Wake {
    pub const ALL: [Wake; 3] = [Wake::Agents, Wake::Plant, Wake::Coordinator];

    /// The last part of the service name.
    pub fn suffix(self) -> &'static str {
        match self {
            Wake::Agents => "wake/agents",
            Wake::Plant => "wake/plant",
            Wake::Coordinator => "wake/coordinator",
        }
    }

    /// `<run-id>/wake/<target>`.
    pub fn service_name(self, run_id: &str) -> String {
        format!("{run_id}/{}", self.suffix())
    }
}

/// Why [`Waiter::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// At least one notification arrived (all pending ones were consumed).
    Notified,
    /// The deadline passed without a notification.
    TimedOut,
    /// SIGINT or SIGTERM was received (only with `TransportConfig::handle_signals`).
    Interrupted,
}

/// How a [`Waiter`] waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitPolicy {
    /// Block in the kernel right away.
    Block,
    /// Poll with `sched_yield` for at most this long, then block. Keep it short (20–50 µs):
    /// processes outnumber cores, and a spinning process steals the core of the one it waits
    /// for.
    SpinThenBlock(std::time::Duration),
}

/// How the waits of a [`Waiter`] have ended, counted since it was created.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WaitCounts {
    /// Waits that returned [`WaitOutcome::Notified`].
    pub notified: u64,
    /// Of those, the ones that found a notification pending when called: they returned at
    /// once, without a poll or a sleep.
    pub pending: u64,
    /// Waits that returned [`WaitOutcome::TimedOut`].
    pub timed_out: u64,
}

impl WaitCounts {
    /// What was counted after `earlier` (an earlier reading of the same waiter).
    pub fn since(self, earlier: WaitCounts) -> WaitCounts {
        WaitCounts {
            notified: self.notified.saturating_sub(earlier.notified),
            pending: self.pending.saturating_sub(earlier.pending),
            timed_out: self.timed_out.saturating_sub(earlier.timed_out),
        }
    }
}

/// Current port counts of a service, for start-up barriers ("are all agents subscribed?").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PortCounts {
    /// Publishers or notifiers.
    pub senders: usize,
    /// Subscribers or listeners.
    pub receivers: usize,
}

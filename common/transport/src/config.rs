//! Configuration of the transport and the service limits computed from it.
//!
//! Every process of a run builds the same [`TransportConfig`] (same run id, same `agents`, same
//! lengths); every service is then opened with identical limits, which `open_or_create` requires.

use std::time::Duration;

use super::error::TransportError;
use super::{Topic, Wake};

/// Longest accepted run id. Node names are `<run-id>/agent-<id>` and must stay within
/// iceoryx2's 128-byte node-name limit.
pub const MAX_RUN_ID_LEN: usize = 64;

/// Settings shared by every process of one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TransportConfig {
    /// Prefix of every node and service name; two runs with different ids never see each other.
    /// `[A-Za-z0-9_.-]`, at most [`MAX_RUN_ID_LEN`] bytes.
    pub run_id: String,
    /// Number of UAV agents `N` in the run.
    pub agents: usize,
    /// Maximum message length in bytes on [`Topic::Control`] and [`Topic::Controls`].
    pub max_message_len: usize,
    /// Maximum message length in bytes on [`Topic::Broadcast`] (one sample per agent per step,
    /// packing up to four channel values).
    pub max_broadcast_len: usize,
    /// Maximum message length in bytes on [`Topic::States`] (all `N` states in one sample).
    pub max_states_len: usize,
    /// How many steps of traffic a subscriber may lag behind before its buffer is full.
    /// Lockstep readers lag by at most one step; the default is 4.
    pub slack_steps: usize,
    /// Processes hosting the agents (`--agents-per-process`): the readers of the control and
    /// states topics. Default `agents`.
    pub agent_processes: usize,
    /// Largest number of neighbours of any agent: the readers of one agent's broadcast
    /// service are its neighbours and the coordinator. Default `agents − 1`.
    pub max_degree: usize,
    /// Samples one [`Topic::Controls`] publisher sends per step: the agents its process hosts.
    /// Default 1.
    pub controls_per_step: usize,
    /// Upper bound of [`Topic::Control`] samples the coordinator sends in one step (step
    /// release, membership, stop, ...). Default 4.
    pub control_msgs_per_step: usize,
    /// Number of latest [`Topic::Control`] samples a late subscriber receives on connecting.
    /// Default 0 (a subscriber sees what is published after it exists).
    pub control_history: usize,
    /// Extra ports and nodes allowed on every service beyond the run's own processes (test
    /// probes, monitors, a restarted process whose dead predecessor is not cleaned yet).
    pub spare_ports: usize,
    /// How long a send may wait for a full subscriber buffer before it fails with
    /// [`TransportError::Send`]. By sizing, a full buffer means a stuck or dead reader.
    pub send_timeout: Duration,
    /// When true (default) SIGINT/SIGTERM are caught and reported as
    /// [`super::WaitOutcome::Interrupted`] by the next wait, so a process can shut down cleanly
    /// and remove its shared memory. When false the default signal dispositions stay.
    pub handle_signals: bool,
}

/// The samples a subscriber of a run's topic may hold at once (it copies each out and lets it
/// go before the next).
pub(crate) const MAX_BORROWED: usize = 2;

impl TransportConfig {
    /// Default settings for a run of `agents` UAVs.
    pub fn new(run_id: impl Into<String>, agents: usize) -> Self {
        Self {
            run_id: run_id.into(),
            agents,
            max_message_len: 4096,
            max_broadcast_len: 1024,
            // postcard: 12 f64 (8 B each) plus id/header per agent, plus an envelope.
            max_states_len: 1024 + 128 * agents,
            slack_steps: 4,
            agent_processes: agents,
            controls_per_step: 1,
            max_degree: agents.saturating_sub(1),
            control_msgs_per_step: 4,
            control_history: 0,
            spare_ports: 4,
            send_timeout: Duration::from_millis(100),
            handle_signals: true,
        }
    }

    /// Checks the run id and the numbers.
    pub fn validate(&self) -> Result<(), TransportError> {
        validate_run_id(&self.run_id)?;
        let bad = |reason: &str| TransportError::InvalidConfig {
            run_id: self.run_id.clone(),
            reason: reason.to_string(),
        };
        if self.agents == 0 {
            return Err(bad("agents must be at least 1"));
        }
        if self.max_message_len == 0 || self.max_broadcast_len == 0 || self.max_states_len == 0 {
            return Err(bad("message lengths must be at least 1 byte"));
        }
        if self.agent_processes == 0 || self.agent_processes > self.agents || self.max_degree >= self.agents.max(2) {
            return Err(bad("agent_processes must be in 1..=agents and max_degree below agents"));
        }
        if self.slack_steps == 0 || self.control_msgs_per_step == 0 {
            return Err(bad("slack_steps and control_msgs_per_step must be at least 1"));
        }
        Ok(())
    }

    /// Processes of the run that may hold ports: N agents, coordinator, plant, launcher, plus
    /// the spare.
    pub(crate) fn participants(&self) -> usize {
        self.agents + 3 + self.spare_ports
    }

    /// The limits every process uses when it opens `topic`.
    pub(crate) fn pubsub_limits(&self, topic: Topic) -> PubSubLimits {
        let n = self.agents;
        let spare = self.spare_ports;
        let slack = self.slack_steps;
        // Per publisher→subscriber connection, per step: Control carries up to
        // `control_msgs_per_step` samples, every other topic exactly one.
        let (max_subscribers, per_step, max_slice_len, history) = match topic {
            // readers: every agent and the plant (coordinator/launcher may listen too)
            Topic::Control => (
                self.agent_processes + 3 + spare,
                self.control_msgs_per_step,
                self.max_message_len,
                self.control_history,
            ),
            // readers: every agent and the coordinator
            Topic::States => (self.agent_processes + 1 + spare, 1, self.max_states_len, 0),
            // readers: every agent, the coordinator and the plant
            Topic::Broadcast => (n + 2 + spare, 1, self.max_broadcast_len, 0),
            // readers: the sender's neighbours, the coordinator (and the plant); sized by the
            // degree, since N services × N readers would not fit in memory at N = 1000
            Topic::BroadcastFrom(_) => (self.max_degree + 2 + spare, 1, self.max_broadcast_len, 0),
            // readers: the plant and the coordinator
            Topic::Controls => (2 + spare, self.controls_per_step.max(1), self.max_message_len, 0),
        };
        // Writers and the nodes that open the service, per topic: every limit is preallocated
        // (and touched) by iceoryx2 in each service's dynamic config, so N services sized for
        // N participants each cost O(N²) memory and start-up time at N = 1000.
        let procs = self.agent_processes;
        let (max_publishers, max_nodes) = match topic {
            Topic::Control | Topic::States => (1 + spare, procs + 3 + spare),
            Topic::BroadcastFrom(_) => (1 + spare, self.max_degree + 3 + spare),
            Topic::Broadcast | Topic::Controls => (self.participants(), self.participants()),
        };
        PubSubLimits {
            max_publishers,
            max_subscribers,
            max_nodes,
            buffer_size: (slack * per_step).max(history).max(1),
            history,
            max_borrowed: MAX_BORROWED,
            max_loaned: 2,
            max_slice_len,
        }
    }

    /// The limits every process uses when it opens the event service `wake`.
    pub(crate) fn event_limits(&self, wake: Wake) -> EventLimits {
        let (spare, procs) = (self.spare_ports, self.agent_processes);
        // Agents: the coordinator wakes every agent process. Plant: every agent process and
        // the coordinator wake the plant. Coordinator: the plant wakes it.
        let (max_listeners, max_notifiers) = match wake {
            Wake::Agents => (procs + 1 + spare, 1 + spare),
            Wake::Plant => (1 + spare, procs + 1 + spare),
            Wake::Coordinator => (1 + spare, 1 + spare),
        };
        EventLimits {
            max_listeners,
            max_notifiers,
            max_nodes: procs + 3 + spare,
        }
    }

    /// Rough upper bound of the shared memory one publisher of `topic` preallocates: iceoryx2
    /// reserves the worst case, `max_subscribers × (buffer + borrowed) + history + loaned`
    /// samples of `max_slice_len` bytes.
    pub fn publisher_footprint_bytes(&self, topic: Topic) -> usize {
        let l = self.pubsub_limits(topic);
        let samples = l.max_subscribers * (l.buffer_size + l.max_borrowed) + l.history + l.max_loaned;
        samples * (l.max_slice_len + 8)
    }

    /// Rough upper bound of the shared memory of a whole run (one Control and one States
    /// publisher, `N` Broadcast and `N` Controls publishers).
    pub fn run_footprint_bytes(&self) -> usize {
        self.publisher_footprint_bytes(Topic::Control)
            + self.publisher_footprint_bytes(Topic::States)
            + self.agents
                * (self.publisher_footprint_bytes(Topic::Broadcast) + self.publisher_footprint_bytes(Topic::Controls))
    }
}

/// Publish-subscribe limits of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PubSubLimits {
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub max_nodes: usize,
    /// Samples per publisher→subscriber connection.
    pub buffer_size: usize,
    pub history: usize,
    pub max_borrowed: usize,
    pub max_loaned: usize,
    pub max_slice_len: usize,
}

/// Event-service limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct EventLimits {
    pub max_listeners: usize,
    pub max_notifiers: usize,
    pub max_nodes: usize,
}

/// Checks that `run_id` is usable as a node/service name prefix.
pub fn validate_run_id(run_id: &str) -> Result<(), TransportError> {
    let bad = |reason| TransportError::InvalidRunId {
        run_id: run_id.to_string(),
        reason,
    };
    if run_id.is_empty() {
        return Err(bad("must not be empty"));
    }
    if run_id.len() > MAX_RUN_ID_LEN {
        return Err(bad("longer than 64 bytes"));
    }
    if !run_id
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
    {
        return Err(bad("only [A-Za-z0-9_.-] are allowed"));
    }
    if run_id.starts_with("iox2") {
        return Err(bad("the prefix `iox2` is reserved by iceoryx2"));
    }
    Ok(())
}

//! The pieces a run is made of: the **plant step** (all UAVs, §2, §13 step 6), one agent's
//! controller with its held neighbour values and inbox ([`AgentSlot`]), faults, and where a
//! run's rows go ([`StepSink`]). The order in which a run calls them is the protocol's.

mod fault;
mod plant;
mod sink;

mod actuators;
mod draw;
mod links;
mod sensors;
mod slow;

pub use actuators::Actuators;
pub use fault::{
    failsafe_controls, injected_records, orphan_telemetry, DropFilter, FaultKind, FaultRecord, Halt, Kill, Restart,
};
pub use links::{Delivery, LinkFaults};
pub use plant::Plant;
pub use sensors::Sensors;
pub use sink::{NullSink, Row, StepSink, Trace};
pub use slow::Slow;

use serde::{Deserialize, Serialize};

use crate::control::{AgentController, CommandEstimator, Inbox, NeighbourValues};
use crate::scenario::Resolved;
use crate::CHANNELS;

/// Why a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Completed,
    Diverged(Divergence),
}

/// One controller per UAV with its held neighbour values and its inbox of pending broadcasts.
pub struct AgentSlot {
    pub controller: AgentController,
    pub neighbours: NeighbourValues,
    pub inbox: Inbox,
    /// Message loss at the sender (`comm_drop_prob`).
    pub drop: DropFilter,
    /// Link faults on what this agent receives (`[[faults]]`).
    pub links: LinkFaults,
    /// Sensor faults on what this agent senses of its own state (`[[faults]]`).
    pub sensors: Sensors,
}

impl AgentSlot {
    /// The agent of UAV `id` (1-based) of a resolved scenario.
    pub fn new(r: &Resolved, id: u32) -> Self {
        let s = &r.scenario;
        let nb = &r.graph.neighbours[id as usize - 1];
        let mut neighbours = NeighbourValues::new(nb);
        neighbours.set_stale_after(s.stale_after_steps());
        let mut controller = AgentController::new(id, s.controller, s.airframe, &r.mechanism, s.dt, r.graph.lambda_max);
        if let Some(p) = &s.command_estimator {
            controller =
                controller.with_estimator(CommandEstimator::new(p, id, s.dt, &s.commands.at(0.0)), &r.mechanism);
        }
        Self {
            controller,
            neighbours,
            inbox: Inbox::new(
                s.comm_delay_steps,
                4 * (nb.len() + 1) * (s.comm_delay_steps as usize + 1),
            ),
            drop: DropFilter::new(s.comm_drop_prob, s.seed, id),
            links: LinkFaults::new(&r.faults, s.seed, id),
            sensors: Sensors::new(&r.faults, s.seed, id),
        }
    }
}

/// What broke down (§5.4), shared by both run modes so they report it alike.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Breakdown {
    /// `Π ∉ (0,1)` on this channel (index into [`CHANNELS`]).
    Constraint(u8),
    /// A non-finite control.
    Control,
    /// A non-finite state after integration.
    State,
}

/// The divergence record of UAV `uav` at step `k`.
pub fn breakdown(uav: u32, what: Breakdown, k: u64, dt: f64) -> Divergence {
    match what {
        Breakdown::Constraint(c) => divergence(uav, c as usize, k, dt, "constraint violated: Π left (0, 1)"),
        Breakdown::Control => divergence(uav, 4, k, dt, "non-finite control"),
        Breakdown::State => divergence(uav, 5, k, dt, "non-finite state"),
    }
}

fn divergence(uav: u32, channel: usize, k: u64, dt: f64, reason: &str) -> Divergence {
    Divergence {
        uav,
        channel: match channel {
            0 => DivergenceChannel::Velocity,
            1 => DivergenceChannel::Roll,
            2 => DivergenceChannel::Pitch,
            3 => DivergenceChannel::Yaw,
            4 => DivergenceChannel::Control,
            _ => DivergenceChannel::State,
        },
        step: k,
        t: k as f64 * dt,
        reason: reason.into(),
    }
}

/// What an in-process run did besides its records.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub outcome: Outcome,
    /// Wall time of the step loop (s).
    pub loop_s: f64,
    pub faults: Vec<FaultRecord>,
    pub alive: Vec<bool>,
    /// Broadcast values triggered (sent) and lost at the sender.
    pub broadcasts_sent: u64,
    pub broadcasts_dropped: u64,
    /// Broadcast values received but discarded by a link fault, summed over the receivers.
    pub link_dropped: u64,
    /// Sensor readings the agents' checks rejected (garbage).
    pub sensor_rejected: u64,
    /// Neighbour·steps during which an agent held a neighbour stale (`comm_stale_after_s`).
    pub stale_neighbour_steps: u64,
}

/// The step at which the barrier transform broke down (§5.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    pub uav: u32,
    pub channel: DivergenceChannel,
    pub step: u64,
    pub t: f64,
    pub reason: String,
}

/// Where a run diverged: one of the four channels ([`CHANNELS`]), the controls or the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DivergenceChannel {
    Velocity,
    Roll,
    Pitch,
    Yaw,
    Control,
    State,
}

impl DivergenceChannel {
    /// The name written in `summary.json` (a channel's is that of [`CHANNELS`]).
    pub fn as_str(self) -> &'static str {
        match self {
            DivergenceChannel::Velocity => CHANNELS[0],
            DivergenceChannel::Roll => CHANNELS[1],
            DivergenceChannel::Pitch => CHANNELS[2],
            DivergenceChannel::Yaw => CHANNELS[3],
            DivergenceChannel::Control => "control",
            DivergenceChannel::State => "state",
        }
    }
}

impl std::fmt::Display for DivergenceChannel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

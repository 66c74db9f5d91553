//! The **agent host** role: one or K UAV agents of a swarm, as a state machine with no I/O.
//!
//! Per step `k` a host takes, in this order (model.md §13, §9.1):
//! 1. the coordinator's membership commands of `k`, then its release of `k`
//!    ([`AgentHost::on_command`]);
//! 2. its neighbours' broadcasts of steps `< k` ([`AgentHost::receive`]);
//! 3. its own states of `k`, from which each hosted agent senses, decides its broadcasts (sent
//!    only on a trigger) and computes its controls ([`AgentHost::sense`], [`AgentHost::act`], or
//!    both at once with [`AgentHost::step`]).
//!
//! What it sends goes to an [`AgentOutput`] the driver implements: a driver moves the bytes
//! (shared memory, the network, or straight into the other roles of an in-process run).

use dstc_core::control::{Broadcast, CommandProfile, Commands};
use dstc_core::model::UavState;
use dstc_core::scenario::Resolved;
use dstc_core::sim::{AgentSlot, Delivery};
use serde::{Deserialize, Serialize};

use crate::msg::{Command, ControlsMsg, Header};

/// What one hosted agent sent and rejected (`agent-<id>.json`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentReport {
    pub id: u32,
    /// Broadcast samples published (one per step with at least one trigger).
    pub broadcast_samples: u64,
    /// Channel values broadcast, per channel.
    pub broadcasts: [u64; 4],
    pub controls_sent: u64,
    /// Channel values lost at the sender (`comm_drop_prob`).
    pub dropped: u64,
    /// Received samples that failed their checks.
    pub rejected: u64,
    /// Channel values received from a neighbour but discarded by a link fault (docs/faults.md).
    #[serde(default)]
    pub link_dropped: u64,
    /// Readings of its own state its sensor check rejected (a `garbage` fault).
    #[serde(default)]
    pub sensor_rejected: u64,
    /// Neighbour·steps it held a neighbour stale (`comm_stale_after_s`).
    #[serde(default)]
    pub stale_neighbour_steps: u64,
}

/// Where a host's messages go. Every method may fail with the driver's error, which the host
/// hands back unchanged.
pub trait AgentOutput {
    type Error;
    /// Publish the broadcast of hosted agent `slot` (an index into the host's agents).
    fn broadcast(&mut self, slot: usize, b: &Broadcast) -> Result<(), Self::Error>;
    /// Send one agent's controls of a step to the plant.
    fn controls(&mut self, m: &ControlsMsg) -> Result<(), Self::Error>;
}

/// What an agent driver asks of the agents it hosts, whatever their work: the real role
/// ([`AgentHost`]: controllers and triggering mechanisms) and the floor's
/// [`crate::null::NullAgents`] (the same messages on the same schedule of ports, no work) both
/// implement it, so one driver runs either. [`AgentHost`]'s implementation says what each method
/// does in a real run.
pub trait AgentWork {
    /// The step the host runs next.
    fn step_index(&self) -> u64;
    /// Number of hosted agents.
    fn len(&self) -> usize;
    /// Whether the host has no agents.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The UAV ids hosted, in slot order.
    fn ids(&self) -> impl Iterator<Item = u32> + '_;
    /// A command of the coordinator for step `step` ([`AgentHost::on_command`]).
    fn on_command(&mut self, step: u64, c: &Command) -> Result<Released, Refused>;
    /// A broadcast read from neighbour `from`'s service for hosted agent `slot`
    /// ([`AgentHost::receive`]).
    fn receive(&mut self, slot: usize, from: u32, b: &Broadcast) -> Result<(), Refused>;
    /// Counts a sample the driver could not decode against hosted agent `slot`.
    fn reject(&mut self, slot: usize);
    /// Hosted agent `slot`'s step from its own state: its broadcast (if any), then its
    /// controls, through `out`. Returns true after a constraint violation ([`AgentHost::step`]).
    fn step<O: AgentOutput>(
        &mut self,
        slot: usize,
        state: &UavState,
        last: bool,
        out: &mut O,
    ) -> Result<bool, O::Error>;
    /// Every hosted agent has run the step: the host moves to the next.
    fn finish_step(&mut self);
}

/// What a command from the coordinator means to the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Released {
    /// Nothing to do yet (a membership change, or a start).
    No,
    /// Step `k` may run; `last` marks the final row (nothing broadcast, nothing integrated).
    Step { last: bool },
    /// The coordinator stopped the run.
    Stop,
}

/// Why a sample was refused by the host (counted in `rejected`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refused {
    /// A broadcast that does not come from the neighbour whose service carried it, comes from
    /// the receiver itself, or is from the future.
    Broadcast,
    /// A command of another step, or one that makes no sense here.
    Command,
}

/// One hosted agent: its controller and what it counted.
struct Hosted {
    slot: AgentSlot,
    /// The graph's full neighbour list `(j, a_ij)`, to take a restarted neighbour back.
    graph: Vec<(u32, f64)>,
    report: AgentReport,
    /// Left the swarm (in-process kills); skipped until [`AgentHost::rejoin`].
    dead: bool,
    /// The sense phase of this step ended in a constraint violation on this channel.
    violation: Option<u8>,
}

/// One or K agents of a run (UAVs `first ..= first + K − 1`, or any set in-process).
pub struct AgentHost {
    run: u64,
    dt: f64,
    /// Delivery delay of broadcasts in steps (model.md §9.1).
    delay: u64,
    commands: CommandProfile,
    agents: Vec<Hosted>,
    /// Step to run next.
    k: u64,
    /// The commands of step `cmd_step` (computed once per step).
    cmd: Commands,
    cmd_step: Option<u64>,
}

impl AgentHost {
    /// Hosts the agents `ids` of a resolved scenario; `gone` have left the swarm already (a
    /// restarted agent joins a swarm without them). `first_step` is 0, or a restart's step.
    pub fn new(r: &Resolved, run: u64, ids: impl IntoIterator<Item = u32>, gone: &[u32], first_step: u64) -> Self {
        let agents = ids.into_iter().map(|id| hosted(r, id, gone, first_step)).collect();
        Self {
            run,
            dt: r.scenario.dt,
            delay: r.scenario.comm_delay_steps,
            commands: r.scenario.commands.clone(),
            agents,
            k: first_step,
            cmd: Commands::default(),
            cmd_step: None,
        }
    }

    /// The neighbours hosted agent `slot` listens to (ids, in graph order).
    pub fn neighbours(&self, slot: usize) -> &[u32] {
        self.agents[slot].slot.neighbours.ids()
    }

    /// Sense phase of hosted agent `slot` at step `k` from its own state: due broadcasts are
    /// released into the held values, the controller senses (its mechanism's contexts see those
    /// held values and their weights), and what its mechanism fired is broadcast (not at the
    /// final row). Returns the channel of a constraint violation, if any.
    pub fn sense<O: AgentOutput>(
        &mut self,
        slot: usize,
        state: &UavState,
        last: bool,
        out: &mut O,
    ) -> Result<Option<u8>, O::Error> {
        let k = self.k;
        let t = k as f64 * self.dt;
        if self.cmd_step != Some(k) {
            self.cmd = self.commands.at(t);
            self.cmd_step = Some(k);
        }
        let h = &mut self.agents[slot];
        h.slot.inbox.release(k, &mut h.slot.neighbours);
        h.report.stale_neighbour_steps += h.slot.neighbours.update_staleness(k);
        h.violation = None;
        let seen;
        let state = if h.slot.sensors.is_empty() {
            state
        } else {
            seen = h.slot.sensors.sense(k, state);
            h.report.sensor_rejected = h.slot.sensors.rejected;
            &seen
        };
        match h.slot.controller.sense(k, t, state, &self.cmd, &h.slot.neighbours) {
            Ok(mut b) => {
                if !last {
                    for (c, n) in h.report.broadcasts.iter_mut().enumerate() {
                        *n += ((b.mask >> c) & 1) as u64;
                    }
                    h.report.dropped += h.slot.drop.apply(&mut b);
                    if !b.is_empty() {
                        out.broadcast(slot, &b)?;
                        h.report.broadcast_samples += 1;
                    }
                }
                Ok(None)
            }
            Err(v) => {
                h.violation = Some(v.channel);
                Ok(Some(v.channel))
            }
        }
    }

    /// Act phase of hosted agent `slot`: with a delivery delay of 0 the broadcasts of this very
    /// step are released first (the in-process run delivers them between the phases); the controls are computed from the held values
    /// and sent — or, after a violation, a controls message that reports it.
    pub fn act<O: AgentOutput>(&mut self, slot: usize, out: &mut O) -> Result<(), O::Error> {
        let header = Header {
            run: self.run,
            step: self.k,
            sender: self.agents[slot].slot.controller.id(),
        };
        let h = &mut self.agents[slot];
        let msg = match h.violation {
            None => {
                if self.delay == 0 {
                    h.slot.inbox.release(self.k, &mut h.slot.neighbours);
                    // Counted once per step, at sense.
                    h.slot.neighbours.update_staleness(self.k);
                }
                let (controls, telemetry) = h.slot.controller.act(&h.slot.neighbours);
                ControlsMsg {
                    header,
                    controls,
                    telemetry,
                    violation: None,
                }
            }
            Some(c) => ControlsMsg {
                header,
                controls: Default::default(),
                telemetry: Default::default(),
                violation: Some(c),
            },
        };
        out.controls(&msg)?;
        h.report.controls_sent += 1;
        Ok(())
    }

    /// Whether hosted agent `slot` has left the swarm (in-process kills).
    pub fn is_dead(&self, slot: usize) -> bool {
        self.agents[slot].dead
    }

    /// Hosted agent `slot` dies (in-process kills): it is skipped from now on.
    pub fn kill(&mut self, slot: usize) {
        self.agents[slot].dead = true;
    }

    /// Hosted agent `slot` starts again as a fresh agent at this step, without the agents in
    /// `gone` (in-process restarts; a restarted process builds a new host instead).
    pub fn rejoin(&mut self, r: &Resolved, slot: usize, gone: &[u32]) {
        let id = self.agents[slot].slot.controller.id();
        let report = std::mem::take(&mut self.agents[slot].report);
        self.agents[slot] = hosted(r, id, gone, self.k);
        self.agents[slot].report = report;
    }

    /// What each hosted agent counted, in slot order.
    pub fn reports(&self) -> impl Iterator<Item = &AgentReport> {
        self.agents.iter().map(|h| &h.report)
    }
}

impl AgentWork for AgentHost {
    /// The step the host runs next.
    fn step_index(&self) -> u64 {
        self.k
    }

    /// Number of hosted agents.
    fn len(&self) -> usize {
        self.agents.len()
    }

    /// The UAV ids hosted, in slot order.
    fn ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.agents.iter().map(|h| h.slot.controller.id())
    }

    /// A command of the coordinator for step `step`. Membership changes of step `k` come
    /// before its release and take effect at once.
    fn on_command(&mut self, step: u64, c: &Command) -> Result<Released, Refused> {
        match *c {
            Command::Stop { .. } => Ok(Released::Stop),
            Command::Start => Ok(Released::No),
            Command::Step { last } if step == self.k => Ok(Released::Step { last }),
            Command::Members { dead } if step == self.k => {
                for h in self.agents.iter_mut() {
                    h.slot.neighbours.remove(dead);
                    h.slot.inbox.forget(dead);
                }
                Ok(Released::No)
            }
            Command::Joined { id } if step == self.k => {
                let k = self.k;
                for h in self.agents.iter_mut().filter(|h| h.slot.controller.id() != id) {
                    h.slot.neighbours.restore(id, &h.graph, k);
                }
                Ok(Released::No)
            }
            _ => Err(Refused::Command),
        }
    }

    /// A broadcast read from neighbour `from`'s service for hosted agent `slot`: kept in its
    /// inbox until due (model.md §9.1) if it is `from`'s own, of a step not after this one,
    /// and from a current neighbour; refused (and counted) if it is not what the service
    /// promises. A link fault on `from → slot` may discard it (counted in `link_dropped`: it
    /// was sent and received) or make it due later (docs/faults.md).
    fn receive(&mut self, slot: usize, from: u32, b: &Broadcast) -> Result<(), Refused> {
        let h = &mut self.agents[slot];
        if h.dead {
            return Ok(());
        }
        if b.uav != from || b.uav == h.slot.controller.id() || b.step > self.k {
            h.report.rejected += 1;
            return Err(Refused::Broadcast);
        }
        if h.slot.neighbours.ids().contains(&b.uav) {
            match h.slot.links.decide(from, b.step) {
                Delivery::Deliver { extra_steps } => h.slot.inbox.push_delayed(*b, extra_steps),
                Delivery::Drop => h.report.link_dropped += b.count() as u64,
            }
        }
        Ok(())
    }

    /// Counts a sample the driver could not decode against hosted agent `slot`.
    fn reject(&mut self, slot: usize) {
        self.agents[slot].report.rejected += 1;
    }

    /// [`Self::sense`] then [`Self::act`] for one agent (any delivery delay of 1 or more).
    fn step<O: AgentOutput>(
        &mut self,
        slot: usize,
        state: &UavState,
        last: bool,
        out: &mut O,
    ) -> Result<bool, O::Error> {
        let violated = self.sense(slot, state, last, out)?;
        self.act(slot, out)?;
        Ok(violated.is_some())
    }

    /// Every hosted agent has run step `k`: the host moves to `k + 1`.
    fn finish_step(&mut self) {
        self.k += 1;
    }
}

fn hosted(r: &Resolved, id: u32, gone: &[u32], first_step: u64) -> Hosted {
    let mut slot = AgentSlot::new(r, id);
    slot.neighbours.start_at(first_step);
    for &d in gone {
        slot.neighbours.remove(d);
    }
    Hosted {
        slot,
        graph: r.graph.neighbours[id as usize - 1].clone(),
        report: AgentReport {
            id,
            ..AgentReport::default()
        },
        dead: false,
        violation: None,
    }
}

//! The **null roles** of the IPC floor: an agent host and a plant that send the real roles'
//! messages, of the real sizes, through the same outputs, but do no work — no controller, no
//! triggering mechanism, no physics, no rows. A driver generic over [`AgentWork`] and
//! [`PlantWork`] runs them exactly as it runs [`crate::AgentHost`] and [`crate::PlantRole`], so
//! the floor measures the drivers' own cost (ports, waits, wake-ups, encoding and decoding).
//!
//! The coordinator needs no null role: it does no work (the floor's driver only logs its
//! count nowhere).

use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::model::UavState;

use crate::agent::{AgentOutput, AgentWork, Refused, Released};
use crate::msg::{Command, ControlsMsg, Header};
use crate::plant::{PlantOutput, PlantWork, Stale, StepEnd};
use crate::roster::StepRoster;

/// Whether agent `id` publishes a broadcast at `step` on the floor's schedule: every `every`
/// steps, staggered by id (0: never).
pub fn sends_at(step: u64, id: u32, every: u64) -> bool {
    every > 0 && (step + id as u64).is_multiple_of(every)
}

/// The broadcast a null agent publishes: every channel set (a real broadcast always carries
/// four values, whatever fired), all zero.
pub fn null_broadcast(id: u32, step: u64) -> Broadcast {
    Broadcast {
        uav: id,
        step,
        mask: 0b1111,
        values: [0.0; 4],
        command: None,
    }
}

/// The controls a null agent sends: the real message with zero controls and telemetry, but
/// for the channels that "fired" (all of them at a step it broadcast), so that the plant's
/// quiet set says whose broadcast services to read, as in a real run.
pub fn null_controls(run: u64, id: u32, step: u64, broadcast: bool) -> ControlsMsg {
    ControlsMsg {
        header: Header { run, step, sender: id },
        controls: Default::default(),
        telemetry: Telemetry {
            fired_mask: if broadcast { 0b1111 } else { 0 },
            ..Telemetry::default()
        },
        violation: None,
    }
}

/// One or K agents of the floor: each publishes [`null_broadcast`] every `every` steps
/// ([`sends_at`]) and [`null_controls`] every step. What it reads it checks as the real host
/// does, and forgets.
#[derive(Clone, Debug)]
pub struct NullAgents {
    run: u64,
    ids: Vec<u32>,
    every: u64,
    k: u64,
}

impl NullAgents {
    /// Hosts `ids` in run `run` from step `first_step`, broadcasting every `every` steps.
    pub fn new(run: u64, ids: impl IntoIterator<Item = u32>, first_step: u64, every: u64) -> Self {
        Self {
            run,
            ids: ids.into_iter().collect(),
            every,
            k: first_step,
        }
    }
}

impl AgentWork for NullAgents {
    fn step_index(&self) -> u64 {
        self.k
    }
    fn len(&self) -> usize {
        self.ids.len()
    }
    fn ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.ids.iter().copied()
    }
    fn on_command(&mut self, step: u64, c: &Command) -> Result<Released, Refused> {
        match *c {
            Command::Stop { .. } => Ok(Released::Stop),
            Command::Start => Ok(Released::No),
            Command::Step { last } if step == self.k => Ok(Released::Step { last }),
            // No consensus terms to change.
            Command::Members { .. } | Command::Joined { .. } if step == self.k => Ok(Released::No),
            _ => Err(Refused::Command),
        }
    }
    fn receive(&mut self, slot: usize, from: u32, b: &Broadcast) -> Result<(), Refused> {
        // The real host's checks, then nothing kept.
        if b.uav != from || b.uav == self.ids[slot] || b.step > self.k {
            return Err(Refused::Broadcast);
        }
        Ok(())
    }
    fn reject(&mut self, _slot: usize) {}
    fn step<O: AgentOutput>(
        &mut self,
        slot: usize,
        _state: &UavState,
        last: bool,
        out: &mut O,
    ) -> Result<bool, O::Error> {
        let id = self.ids[slot];
        // As a real agent: nothing broadcast at the final row.
        let fired = !last && sends_at(self.k, id, self.every);
        if fired {
            out.broadcast(slot, &null_broadcast(id, self.k))?;
        }
        out.controls(&null_controls(self.run, id, self.k, fired))?;
        Ok(false)
    }
    fn finish_step(&mut self) {
        self.k += 1;
    }
}

/// The plant of the floor: takes one control per live agent and step, then publishes states
/// of every UAV — fixed values, the real sample — with the real deaths and quiet set.
#[derive(Clone, Debug)]
pub struct NullPlant {
    steps: u64,
    k: u64,
    states: Vec<UavState>,
    /// Whose control of this step is in, who is alive, quiet, newly dead.
    roster: StepRoster,
    stopped: bool,
}

impl NullPlant {
    /// The plant of `agents` UAVs over steps `0..=steps`.
    pub fn new(agents: usize, steps: u64) -> Self {
        Self {
            steps,
            k: 0,
            states: vec![UavState::from_array(&[0.0; 12]); agents],
            roster: StepRoster::new(agents),
            stopped: false,
        }
    }
}

impl PlantWork for NullPlant {
    fn step_index(&self) -> u64 {
        self.k
    }
    fn stopped(&self) -> bool {
        self.stopped
    }
    fn start<O: PlantOutput>(&mut self, out: &mut O) -> Result<(), O::Error> {
        self.roster.begin_step();
        out.states(0, &self.states, &[], &[])
    }
    fn on_command<O: PlantOutput>(&mut self, step: u64, c: &Command, out: &mut O) -> Result<bool, O::Error> {
        match *c {
            Command::Stop { .. } => self.stopped = true,
            Command::Step { .. } if step == self.k => return Ok(true),
            Command::Joined { id } if step == self.k => {
                self.roster.rejoin(id);
                out.states(self.k, &self.states, &[], &[])?;
            }
            _ => {}
        }
        Ok(false)
    }
    fn on_controls(&mut self, m: &ControlsMsg) -> Result<(), Stale> {
        self.roster.take(self.k, m).map(drop)
    }
    fn roster(&self) -> &StepRoster {
        &self.roster
    }
    fn confirm_dead(&mut self, id: u32) {
        self.roster.confirm_dead(id);
    }
    fn finish_step<O: PlantOutput>(&mut self, out: &mut O) -> Result<StepEnd, O::Error> {
        if self.k == self.steps {
            return Ok(StepEnd::Done);
        }
        out.states(self.k + 1, &self.states, self.roster.dead_now(), self.roster.quiet())?;
        self.k += 1;
        self.roster.begin_step();
        Ok(StepEnd::Next)
    }
}

#[cfg(test)]
mod tests;

//! The **plant** role: integrates every UAV's 6-DOF model in lockstep, as a state machine with
//! no I/O.
//!
//! Per step `k` it takes the coordinator's commands of `k` ([`PlantRole::on_command`]: the
//! release, a restarted agent taking its UAV back, a stop) and one control per live agent
//! ([`PlantRole::on_controls`]; each UAV is integrated as soon as its control is in). A driver
//! that finds an agent dead says so ([`PlantRole::confirm_dead`]); its UAV then flies under the
//! failsafe. Once every UAV has its control, [`PlantRole::finish_step`] publishes the states of
//! `k + 1` (with the deaths of `k` and the quiet set of `k`) and records the row of `k`.

use dstc_core::control::Telemetry;
use dstc_core::model::{Controls, UavState};
use dstc_core::scenario::{Failsafe, Resolved};
pub use dstc_core::sim::Row;
use dstc_core::sim::{breakdown, Actuators, Breakdown, Divergence, Plant};

use crate::msg::{Command, ControlsMsg};
use crate::roster::StepRoster;

/// Where the plant's messages and rows go.
pub trait PlantOutput {
    type Error;
    /// Publish the states of every UAV at `step`: `dead` are the agents found dead while
    /// waiting for the step before, `quiet[i]` marks UAV `i + 1` as known silent at `step − 1`
    /// (an empty slice: none known).
    fn states(&mut self, step: u64, states: &[UavState], dead: &[u32], quiet: &[bool]) -> Result<(), Self::Error>;
    /// Record the row of step `k` (`last`: the final row, with no integration after it).
    fn row(&mut self, k: u64, r: &Row<'_>, last: bool) -> Result<(), Self::Error>;
}

/// What a plant driver asks of the plant, whatever its work: the real role ([`PlantRole`]:
/// every UAV's model, the trajectory rows) and the floor's [`crate::null::NullPlant`] (states
/// of the real size, nothing integrated, nothing recorded) both implement it, so one driver
/// runs either. [`PlantRole`]'s implementation says what each method does in a real run.
pub trait PlantWork {
    /// The step the plant is waiting for.
    fn step_index(&self) -> u64;
    /// Whether a stop came from the coordinator.
    fn stopped(&self) -> bool;
    /// The run starts: the states of step 0 go out.
    fn start<O: PlantOutput>(&mut self, out: &mut O) -> Result<(), O::Error>;
    /// A command of the coordinator; true for the release of the current step
    /// ([`PlantRole::on_command`]).
    fn on_command<O: PlantOutput>(&mut self, step: u64, c: &Command, out: &mut O) -> Result<bool, O::Error>;
    /// An agent's control of the current step ([`PlantRole::on_controls`]).
    fn on_controls(&mut self, m: &ControlsMsg) -> Result<(), Stale>;
    /// Who the current step waits for, who is alive, quiet, newly dead.
    fn roster(&self) -> &StepRoster;
    /// Whether every UAV has its control of this step.
    fn complete(&self) -> bool {
        self.roster().complete()
    }
    /// The agents whose control of this step is still missing (1-based ids).
    fn missing(&self) -> impl Iterator<Item = u32> + '_ {
        self.roster().missing()
    }
    /// Agent `id` is dead ([`PlantRole::confirm_dead`]).
    fn confirm_dead(&mut self, id: u32);
    /// Every control of the step is in: the states of the next step go out
    /// ([`PlantRole::finish_step`]).
    fn finish_step<O: PlantOutput>(&mut self, out: &mut O) -> Result<StepEnd, O::Error>;
}

/// How a step ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StepEnd {
    /// The states of the next step are out.
    Next,
    /// The final row is recorded.
    Done,
    /// The run broke down at this step.
    Diverged(Divergence),
}

/// A control of another step, or a second one from the same agent (counted as rejected).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stale;

/// What the plant counted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlantTally {
    pub controls_received: u64,
    pub states_sent: u64,
    pub rejected: u64,
    /// Restarted agents that took their UAV back: (agent, step).
    pub rejoined: Vec<(u32, u64)>,
}

/// The plant of a run: every UAV's model, and the step's controls as they come in.
pub struct PlantRole {
    plant: Plant,
    steps: u64,
    dt: f64,
    failsafe: Failsafe,
    commands: dstc_core::control::CommandProfile,
    k: u64,
    /// The controls each agent sent last (or the failsafe's), as commanded.
    controls: Vec<Controls>,
    /// What the plant flies: `controls` through the actuator faults (docs/faults.md); the row
    /// records these.
    applied: Vec<Controls>,
    actuators: Actuators,
    tels: Vec<Telemetry>,
    /// Whose control of this step is in, who is alive, quiet, newly dead.
    roster: StepRoster,
    /// UAVs already integrated to the next step.
    advanced: Vec<bool>,
    /// The states of step `k`, kept for its row while the next ones go out.
    row: Vec<UavState>,
    /// The lowest id that reported a constraint violation at this step, and its channel.
    violation: Option<(u32, u8)>,
    stopped: bool,
    pub tally: PlantTally,
}

impl PlantRole {
    pub fn new(r: &Resolved) -> Self {
        let n = r.scenario.agents;
        let plant = Plant::new(r);
        let row = plant.states().to_vec();
        Self {
            plant,
            steps: r.steps,
            dt: r.scenario.dt,
            failsafe: r.scenario.failsafe,
            commands: r.scenario.commands.clone(),
            k: 0,
            controls: vec![Controls::default(); n],
            applied: vec![Controls::default(); n],
            actuators: Actuators::new(&r.faults, n),
            tels: vec![Telemetry::default(); n],
            roster: StepRoster::new(n),
            advanced: vec![false; n],
            row,
            violation: None,
            stopped: false,
            tally: PlantTally::default(),
        }
    }

    /// The states of every UAV at the current step.
    pub fn states(&self) -> &[UavState] {
        self.plant.states()
    }

    /// Per UAV: its agent is alive.
    pub fn alive(&self) -> &[bool] {
        self.roster.alive()
    }

    /// A new step: every live agent's control awaited, nothing integrated or violated yet.
    fn begin_step(&mut self) {
        self.roster.begin_step();
        self.advanced.fill(false);
        self.violation = None;
    }

    /// The states of `step`; with `news`, this step's deaths and quiet set with them.
    fn publish<O: PlantOutput>(&mut self, out: &mut O, step: u64, news: bool) -> Result<(), O::Error> {
        let (dead, quiet): (&[u32], &[bool]) = if news {
            (self.roster.dead_now(), self.roster.quiet())
        } else {
            (&[], &[])
        };
        out.states(step, self.plant.states(), dead, quiet)?;
        self.tally.states_sent += 1;
        Ok(())
    }
}

impl PlantWork for PlantRole {
    /// The step the plant is waiting for.
    fn step_index(&self) -> u64 {
        self.k
    }

    /// Whether a stop came from the coordinator.
    fn stopped(&self) -> bool {
        self.stopped
    }

    /// The run starts: the states of step 0 go out.
    fn start<O: PlantOutput>(&mut self, out: &mut O) -> Result<(), O::Error> {
        self.begin_step();
        self.publish(out, 0, false)
    }

    /// A command of the coordinator. Returns true for the release of the current step. A
    /// restarted agent takes its UAV back from this step: it needs the states of this step,
    /// published before it existed, so they go out again.
    fn on_command<O: PlantOutput>(&mut self, step: u64, c: &Command, out: &mut O) -> Result<bool, O::Error> {
        match *c {
            Command::Stop { .. } => self.stopped = true,
            Command::Step { .. } if step == self.k => return Ok(true),
            Command::Joined { id } if step == self.k => {
                if self.roster.rejoin(id) {
                    self.tally.rejoined.push((id, self.k));
                }
                // The quiet set of step k − 1 is spent: the newcomer reads everything.
                self.publish(out, self.k, false)?;
            }
            _ => {}
        }
        Ok(false)
    }

    /// An agent's control. One per live agent and step is taken; a good one is integrated at
    /// once, so only the last one's RK4 step is left when the step's controls are complete.
    fn on_controls(&mut self, m: &ControlsMsg) -> Result<(), Stale> {
        let i = self.roster.take(self.k, m).inspect_err(|_| self.tally.rejected += 1)?;
        self.controls[i] = m.controls;
        self.applied[i] = self.actuators.apply(i, self.k, &m.controls);
        self.tels[i] = m.telemetry;
        // A bad control ends the run in `finish_step`; a good one can fly now.
        if self.k < self.steps && m.violation.is_none() && m.controls.is_finite() {
            self.plant.advance(self.k, i, &self.applied[i]);
            self.advanced[i] = true;
        }
        if let Some(c) = m.violation {
            // The lowest id wins, whatever the order the controls came in.
            if self.violation.is_none_or(|(u, _)| m.header.sender < u) {
                self.violation = Some((m.header.sender, c));
            }
        }
        Ok(())
    }

    fn roster(&self) -> &StepRoster {
        &self.roster
    }

    /// Agent `id` is dead: from this step on its UAV flies under the failsafe, and the next
    /// states announce it.
    fn confirm_dead(&mut self, id: u32) {
        self.roster.confirm_dead(id);
    }

    /// Every control of step `k` is in: the failsafe for orphans, then the states of `k + 1`
    /// go out and the row of `k` is recorded (the agents already compute `k + 1` meanwhile).
    fn finish_step<O: PlantOutput>(&mut self, out: &mut O) -> Result<StepEnd, O::Error> {
        let k = self.k;
        let alive = self.roster.alive();
        self.tally.controls_received += alive.iter().filter(|a| **a).count() as u64;
        if let Some((uav, c)) = self.violation {
            return Ok(StepEnd::Diverged(breakdown(uav, Breakdown::Constraint(c), k, self.dt)));
        }
        let cmd = self.commands.at(k as f64 * self.dt);
        for i in (0..alive.len()).filter(|&i| !alive[i]) {
            (self.controls[i], self.tels[i]) = self.plant.orphan(i, self.failsafe, &cmd, &self.controls[i]);
            // A stuck surface stays stuck under the failsafe.
            self.applied[i] = self.actuators.apply(i, k, &self.controls[i]);
        }
        if let Some(i) = self.controls.iter().position(|u| !u.is_finite()) {
            return Ok(StepEnd::Diverged(breakdown(
                i as u32 + 1,
                Breakdown::Control,
                k,
                self.dt,
            )));
        }
        if k == self.steps {
            let row = Row {
                states: self.plant.states(),
                tels: &self.tels,
                controls: &self.applied,
                alive,
            };
            out.row(k, &row, true)?;
            return Ok(StepEnd::Done);
        }
        self.row.copy_from_slice(self.plant.states());
        // The rest (UAVs under the failsafe), then every UAV moves to k + 1 at once.
        for i in (0..self.advanced.len()).filter(|&i| !self.advanced[i]) {
            self.plant.advance(k, i, &self.applied[i]);
        }
        self.plant.commit();
        let bad = self.plant.states().iter().position(|x| !x.is_finite());
        if bad.is_none() {
            self.publish(out, k + 1, true)?;
        }
        let row = Row {
            states: &self.row,
            tels: &self.tels,
            controls: &self.applied,
            alive: self.roster.alive(),
        };
        out.row(k, &row, false)?;
        if let Some(i) = bad {
            return Ok(StepEnd::Diverged(breakdown(
                i as u32 + 1,
                Breakdown::State,
                k + 1,
                self.dt,
            )));
        }
        self.k += 1;
        self.begin_step();
        Ok(StepEnd::Next)
    }
}

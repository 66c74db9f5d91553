//! The in-process driver: every agent (one [`AgentHost`] of all N), the plant and the
//! coordinator's bookkeeping in one loop, in the order the processes take (§13, §9.1). Messages
//! go straight from one role to the other; the only clock read is the loop's wall time.

use std::convert::Infallible;
use std::time::Instant;

use dstc_core::control::Broadcast;
use dstc_core::model::UavState;
use dstc_core::scenario::Resolved;
use dstc_core::sim::{FaultRecord, Kill, Outcome, Restart, RunResult, StepSink};

use crate::agent::{AgentHost, AgentOutput};
use crate::msg::{Command, ControlsMsg};
use crate::plant::{PlantOutput, PlantRole, Row, StepEnd};

/// Runs a resolved scenario in one process and hands every step to `rec`. `kills` simulates
/// agent deaths at step boundaries exactly as the multi-process run sees them: from the kill
/// step on the plant flies the UAV under the failsafe, and from the next step on the
/// survivors drop it from their consensus terms. `progress` gets the step every 100 steps.
pub fn run_in_process(
    r: &Resolved,
    kills: &[Kill],
    rec: &mut impl StepSink,
    progress: impl FnMut(u64),
) -> std::io::Result<RunResult> {
    run_with_faults(r, kills, &[], rec, progress)
}

/// [`run_in_process`] with restarts: at the boundary of a restart's step a fresh controller
/// takes the UAV back (its transforms start there, its neighbours are the graph's minus the
/// agents that have left), and every other agent takes it back into its consensus terms with
/// held values 0 — exactly what the restarted process and its neighbours do.
pub fn run_with_faults(
    r: &Resolved,
    kills: &[Kill],
    restarts: &[Restart],
    rec: &mut impl StepSink,
    mut progress: impl FnMut(u64),
) -> std::io::Result<RunResult> {
    let n = r.scenario.agents;
    let mut plant = PlantRole::new(r);
    let mut host = AgentHost::new(r, 0, 1..=n as u32, &[], 0);
    let mut wires = Wires {
        broadcasts: Vec::with_capacity(n),
        controls: Vec::with_capacity(n),
    };
    let mut faults = Vec::new();
    let mut members = Membership::new(n);
    let t0 = Instant::now();
    plant.start(&mut Recording(rec))?;
    for k in 0..=r.steps {
        let last = k == r.steps;
        for id in members.boundary(r, &mut host, k, restarts, &mut faults) {
            plant.on_command(k, &Command::Joined { id }, &mut Recording(rec))?;
        }
        for id in members.kill(&mut host, k, kills, plant.alive(), &mut faults) {
            plant.confirm_dead(id);
        }
        // Phase 1: every live agent senses its own state and decides its broadcasts.
        wires.broadcasts.clear();
        for (i, state) in plant.states().iter().enumerate().filter(|(i, _)| plant.alive()[*i]) {
            let Ok(_) = host.sense(i, state, last, &mut wires);
        }
        // The others' broadcasts of this step are on the wire even if one agent failed.
        deliver(&mut host, &wires.broadcasts, rec)?;
        // Phase 2: controls from the values held now (or the violation), to the plant.
        wires.controls.clear();
        for i in (0..n).filter(|&i| plant.alive()[i]) {
            let Ok(()) = host.act(i, &mut wires);
        }
        for m in &wires.controls {
            let _ = plant.on_controls(m);
        }
        match plant.finish_step(&mut Recording(rec))? {
            StepEnd::Next => {}
            StepEnd::Done => break,
            StepEnd::Diverged(d) => return Ok(finish(&host, &plant, faults, Outcome::Diverged(d), t0)),
        }
        host.finish_step();
        if k % 100 == 0 {
            progress(k);
        }
    }
    progress(r.steps);
    Ok(finish(&host, &plant, faults, Outcome::Completed, t0))
}

/// What the agents send within one process: this step's broadcasts and controls.
struct Wires {
    broadcasts: Vec<Broadcast>,
    controls: Vec<ControlsMsg>,
}

impl AgentOutput for Wires {
    type Error = Infallible;
    fn broadcast(&mut self, _: usize, b: &Broadcast) -> Result<(), Infallible> {
        self.broadcasts.push(*b);
        Ok(())
    }
    fn controls(&mut self, m: &ControlsMsg) -> Result<(), Infallible> {
        self.controls.push(*m);
        Ok(())
    }
}

/// The plant's output in process: its rows go to the run's sink; its states are read by the
/// agents straight from the role.
struct Recording<'a, S>(&'a mut S);

impl<S: StepSink> PlantOutput for Recording<'_, S> {
    type Error = std::io::Error;
    fn states(&mut self, _: u64, _: &[UavState], _: &[u32], _: &[bool]) -> std::io::Result<()> {
        Ok(())
    }
    fn row(&mut self, k: u64, r: &Row<'_>, last: bool) -> std::io::Result<()> {
        self.0.step(k, r.states, r.tels, r.controls, r.alive, last)
    }
}

/// The coordinator's membership bookkeeping of an in-process run: deaths announced at the
/// step boundary after they happen, restarts at theirs — the commands a multi-process run
/// sends, applied to the host in the same order.
struct Membership {
    /// Deaths of the last step, announced at this boundary.
    newly_dead: Vec<u32>,
    /// Left the consensus terms (announced) and not back yet.
    gone: Vec<u32>,
    rejoining: Vec<u32>,
}

impl Membership {
    fn new(n: usize) -> Self {
        Self {
            newly_dead: Vec::with_capacity(n),
            gone: Vec::with_capacity(n),
            rejoining: Vec::new(),
        }
    }

    /// Step boundary `k`: the deaths noticed last step leave everybody's consensus, then the
    /// restarts of `k` take their UAVs back. Every new controller is built from the membership
    /// before this boundary's rejoins, then each rejoin is announced in id order.
    fn boundary(
        &mut self,
        r: &Resolved,
        host: &mut AgentHost,
        k: u64,
        restarts: &[Restart],
        faults: &mut [FaultRecord],
    ) -> Vec<u32> {
        for d in self.newly_dead.drain(..) {
            self.gone.push(d);
            let _ = host.on_command(k, &Command::Members { dead: d });
        }
        self.rejoining.clear();
        self.rejoining
            .extend(restarts.iter().filter(|x| x.step == k).map(|x| x.agent));
        self.rejoining.sort_unstable();
        for &id in &self.rejoining {
            host.rejoin(r, id as usize - 1, &self.gone);
        }
        for &id in &self.rejoining {
            self.gone.retain(|&g| g != id);
            let _ = host.on_command(k, &Command::Joined { id });
            if let Some(f) = faults.iter_mut().rev().find(|f| f.agent == id) {
                f.rejoined_at_step = Some(k);
            }
        }
        self.rejoining.clone()
    }

    /// The kills of step `k`: from this step on the plant flies the UAV under the failsafe.
    fn kill(
        &mut self,
        host: &mut AgentHost,
        k: u64,
        kills: &[Kill],
        alive: &[bool],
        faults: &mut Vec<FaultRecord>,
    ) -> Vec<u32> {
        let first = self.newly_dead.len();
        for kill in kills.iter().filter(|x| x.step == k) {
            let i = kill.agent as usize - 1;
            if alive[i] && !self.newly_dead[first..].contains(&kill.agent) {
                host.kill(i);
                self.newly_dead.push(kill.agent);
                faults.push(FaultRecord {
                    agent: kill.agent,
                    kind: "killed".into(),
                    at_step: k,
                    detected_at_step: k,
                    detected_after_ms: 0.0,
                    rejoined_at_step: None,
                });
            }
        }
        self.newly_dead[first..].to_vec()
    }
}

fn finish(host: &AgentHost, plant: &PlantRole, faults: Vec<FaultRecord>, outcome: Outcome, t0: Instant) -> RunResult {
    let mut res = RunResult {
        outcome,
        loop_s: t0.elapsed().as_secs_f64(),
        faults,
        alive: plant.alive().to_vec(),
        broadcasts_sent: 0,
        broadcasts_dropped: 0,
    };
    for rep in host.reports() {
        res.broadcasts_sent += rep.broadcasts.iter().sum::<u64>();
        res.broadcasts_dropped += rep.dropped;
    }
    res
}

/// Hands each broadcast to the sender's neighbours and logs it.
fn deliver(host: &mut AgentHost, broadcasts: &[Broadcast], rec: &mut impl StepSink) -> std::io::Result<()> {
    for b in broadcasts {
        rec.broadcast(b)?;
        let sender = b.uav as usize - 1;
        // The graph is undirected: whoever the sender listens to also hears it.
        for idx in 0..host.neighbours(sender).len() {
            let j = host.neighbours(sender)[idx];
            let _ = host.receive(j as usize - 1, b.uav, b);
        }
    }
    Ok(())
}

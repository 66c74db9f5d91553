//! The in-process driver: every agent (one [`AgentHost`] of all N), the plant and the
//! coordinator's bookkeeping in one loop, in the order the processes take (§13, §9.1). Messages
//! go straight from one role to the other; the only clock read is the loop's wall time.

use std::convert::Infallible;
use std::time::Instant;

use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::model::Controls;
use dstc_core::scenario::Resolved;
use dstc_core::sim::{breakdown, Breakdown, FaultRecord, Kill, Outcome, Plant, Restart, RunResult, StepSink};

use crate::agent::{AgentHost, AgentOutput};
use crate::msg::{Command, ControlsMsg};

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
    let s = &r.scenario;
    let n = s.agents;
    let dt = s.dt;
    let mut plant = Plant::new(r);
    let mut host = AgentHost::new(r, 0, 1..=n as u32, &[], 0);
    let mut wires = Wires {
        broadcasts: Vec::with_capacity(n),
        controls: vec![Controls::default(); n],
        tels: vec![Telemetry::default(); n],
    };
    let mut alive = vec![true; n];
    let mut res = RunResult {
        outcome: Outcome::Completed,
        loop_s: 0.0,
        faults: vec![],
        alive: vec![],
        broadcasts_sent: 0,
        broadcasts_dropped: 0,
    };
    let mut members = Membership::new(n);
    let t0 = Instant::now();
    for k in 0..=r.steps {
        let t = k as f64 * dt;
        let last = k == r.steps;
        members.boundary(r, &mut host, k, restarts, &mut alive, &mut res.faults);
        members.kill(&mut host, k, kills, &mut alive, &mut res.faults);
        // Phase 1: every live agent senses its own state and decides its broadcasts.
        wires.broadcasts.clear();
        let mut violated = None;
        for (i, state) in plant.states().iter().enumerate().filter(|(i, _)| alive[*i]) {
            let Ok(v) = host.sense(i, state, last, &mut wires);
            if let Some(c) = v {
                violated.get_or_insert((i, c));
            }
        }
        // The others' broadcasts of this step are on the wire even if one agent failed.
        deliver(&mut host, &wires.broadcasts, rec)?;
        if let Some((i, c)) = violated {
            let d = breakdown(i as u32 + 1, Breakdown::Constraint(c), k, dt);
            return Ok(finish(res, &host, Outcome::Diverged(d), t0, alive));
        }
        // Phase 2: controls from the values held now; the plant's failsafe for orphans.
        let cmd = s.commands.at(t);
        for (i, &live) in alive.iter().enumerate() {
            if live {
                let Ok(()) = host.act(i, &mut wires);
            } else {
                (wires.controls[i], wires.tels[i]) = plant.orphan(i, s.failsafe, &cmd, &wires.controls[i]);
            }
        }
        if let Some(i) = wires.controls.iter().position(|u| !u.is_finite()) {
            let d = breakdown(i as u32 + 1, Breakdown::Control, k, dt);
            return Ok(finish(res, &host, Outcome::Diverged(d), t0, alive));
        }
        rec.step(k, plant.states(), &wires.tels, &wires.controls, &alive, last)?;
        if last {
            break;
        }
        plant.step(k, &wires.controls);
        if let Some(i) = plant.states().iter().position(|x| !x.is_finite()) {
            let d = breakdown(i as u32 + 1, Breakdown::State, k + 1, dt);
            return Ok(finish(res, &host, Outcome::Diverged(d), t0, alive));
        }
        host.finish_step();
        if k % 100 == 0 {
            progress(k);
        }
    }
    progress(r.steps);
    Ok(finish(res, &host, Outcome::Completed, t0, alive))
}

/// What the agents send within one process: this step's broadcasts, and each UAV's controls
/// and telemetry.
struct Wires {
    broadcasts: Vec<Broadcast>,
    controls: Vec<Controls>,
    tels: Vec<Telemetry>,
}

impl AgentOutput for Wires {
    type Error = Infallible;
    fn broadcast(&mut self, _: usize, b: &Broadcast) -> Result<(), Infallible> {
        self.broadcasts.push(*b);
        Ok(())
    }
    fn controls(&mut self, m: &ControlsMsg) -> Result<(), Infallible> {
        let i = m.header.sender as usize - 1;
        self.controls[i] = m.controls;
        self.tels[i] = m.telemetry;
        Ok(())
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
        alive: &mut [bool],
        faults: &mut [FaultRecord],
    ) {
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
            alive[id as usize - 1] = true;
            let _ = host.on_command(k, &Command::Joined { id });
            if let Some(f) = faults.iter_mut().rev().find(|f| f.agent == id) {
                f.rejoined_at_step = Some(k);
            }
        }
    }

    /// The kills of step `k`: from this step on the plant flies the UAV under the failsafe.
    fn kill(
        &mut self,
        host: &mut AgentHost,
        k: u64,
        kills: &[Kill],
        alive: &mut [bool],
        faults: &mut Vec<FaultRecord>,
    ) {
        for kill in kills.iter().filter(|x| x.step == k) {
            let i = kill.agent as usize - 1;
            if alive[i] {
                alive[i] = false;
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
    }
}

fn finish(mut res: RunResult, host: &AgentHost, outcome: Outcome, t0: Instant, alive: Vec<bool>) -> RunResult {
    for rep in host.reports() {
        res.broadcasts_sent += rep.broadcasts.iter().sum::<u64>();
        res.broadcasts_dropped += rep.dropped;
    }
    res.outcome = outcome;
    res.loop_s = t0.elapsed().as_secs_f64();
    res.alive = alive;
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

//! The **plant step** (all UAVs, §2, §13 step 6) and the in-process reference run, which calls
//! the agent step and the plant step in exactly the order the processes do (§13, §9.1).

mod plant;
mod record;

pub use plant::Plant;
pub use record::{
    compose_summary, NullSink, Recorder, RunFiles, StepSink, Trace, TrajectoryRecorder, TrajectoryReport,
};

use std::time::Instant;

use crate::control::{AgentController, Broadcast, Inbox, NeighbourValues, Telemetry};
use crate::model::Controls;
use crate::output::{Divergence, Summary};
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
}

impl AgentSlot {
    /// The agent of UAV `id` (1-based) of a resolved scenario.
    pub fn new(r: &Resolved, id: u32) -> Self {
        let s = &r.scenario;
        let nb = &r.graph.neighbours[id as usize - 1];
        Self {
            controller: AgentController::new(id, s.controller, s.airframe, s.mechanism, s.dt, r.graph.lambda_max),
            neighbours: NeighbourValues::new(nb),
            inbox: Inbox::new(
                s.comm_delay_steps,
                4 * (nb.len() + 1) * (s.comm_delay_steps as usize + 1),
            ),
        }
    }
}

fn divergence(uav: u32, channel: usize, k: u64, dt: f64, reason: &str) -> Divergence {
    Divergence {
        uav,
        channel: match channel {
            0..=3 => CHANNELS[channel].to_string(),
            4 => "control".to_string(),
            _ => "state".to_string(),
        },
        step: k,
        t: k as f64 * dt,
        reason: reason.into(),
    }
}

/// Runs a resolved scenario in one process and hands every step to `rec`. `progress` is called
/// with the step count every 100 steps.
pub fn run_in_process(
    r: &Resolved,
    rec: &mut impl StepSink,
    mut progress: impl FnMut(u64),
) -> std::io::Result<(Outcome, f64)> {
    let s = &r.scenario;
    let n = s.agents;
    let dt = s.dt;
    let delay = s.comm_delay_steps;
    let mut plant = Plant::new(r);
    let mut agents: Vec<AgentSlot> = (1..=n as u32).map(|id| AgentSlot::new(r, id)).collect();
    let mut broadcasts = vec![Broadcast::default(); n];
    let mut controls = vec![Controls::default(); n];
    let mut tels = vec![Telemetry::default(); n];
    let t0 = Instant::now();
    for k in 0..=r.steps {
        let t = k as f64 * dt;
        let last = k == r.steps;
        let cmd = s.commands.at(t);
        // Phase 1: every agent senses its own state and decides its broadcasts.
        let mut violated = None;
        for (i, a) in agents.iter_mut().enumerate() {
            a.inbox.release(k, &mut a.neighbours);
            match a.controller.sense(k, t, &plant.states()[i], &cmd) {
                Ok(b) => broadcasts[i] = b,
                Err(v) => {
                    broadcasts[i] = Broadcast::default();
                    violated.get_or_insert((i, v.channel));
                }
            }
        }
        if !last {
            // The others' broadcasts of this step are on the wire even if one agent failed.
            deliver(&mut agents, &broadcasts, rec)?;
            if delay == 0 {
                for a in agents.iter_mut() {
                    a.inbox.release(k, &mut a.neighbours);
                }
            }
        }
        if let Some((i, c)) = violated {
            let d = divergence(i as u32 + 1, c as usize, k, dt, "constraint violated: Π left (0, 1)");
            return Ok((Outcome::Diverged(d), t0.elapsed().as_secs_f64()));
        }
        // Phase 2: controls from the values held now.
        for (i, a) in agents.iter_mut().enumerate() {
            let (u, tel) = a.controller.act(&a.neighbours);
            controls[i] = u;
            tels[i] = tel;
        }
        if let Some(i) = controls.iter().position(|u| !u.is_finite()) {
            return Ok((
                Outcome::Diverged(divergence(i as u32 + 1, 4, k, dt, "non-finite control")),
                t0.elapsed().as_secs_f64(),
            ));
        }
        rec.step(k, plant.states(), &tels, &controls, last)?;
        if last {
            break;
        }
        plant.step(k, &controls);
        if let Some(i) = plant.states().iter().position(|x| !x.is_finite()) {
            return Ok((
                Outcome::Diverged(divergence(i as u32 + 1, 5, k + 1, dt, "non-finite state")),
                t0.elapsed().as_secs_f64(),
            ));
        }
        if k % 100 == 0 {
            progress(k);
        }
    }
    progress(r.steps);
    Ok((Outcome::Completed, t0.elapsed().as_secs_f64()))
}

/// Hands each broadcast to the sender's neighbours' inboxes and logs it.
fn deliver(agents: &mut [AgentSlot], broadcasts: &[Broadcast], rec: &mut impl StepSink) -> std::io::Result<()> {
    for b in broadcasts.iter().filter(|b| !b.is_empty()) {
        rec.broadcast(b)?;
        let sender = b.uav as usize - 1;
        // The graph is undirected: whoever the sender listens to also hears it.
        for idx in 0..agents[sender].neighbours.ids().len() {
            let j = agents[sender].neighbours.ids()[idx];
            agents[j as usize - 1].inbox.push(*b);
        }
    }
    Ok(())
}

/// Builds the summary of a finished in-process run.
pub fn summarize(
    r: &Resolved,
    rec: Recorder,
    outcome: &Outcome,
    wall_s: f64,
    loop_s: f64,
    mode: &str,
) -> std::io::Result<Summary> {
    rec.finish(r, outcome, wall_s, loop_s, mode)
}

//! The in-process run: every agent, the plant and the coordinator's bookkeeping in one loop,
//! in exactly the order the processes take (§13, §9.1).

use std::time::Instant;

use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::model::Controls;
use dstc_core::scenario::Resolved;
use dstc_core::sim::{
    breakdown, AgentSlot, Breakdown, FaultRecord, Kill, Outcome, Plant, Restart, RunResult, StepSink,
};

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
    let delay = s.comm_delay_steps;
    let mut plant = Plant::new(r);
    let mut agents: Vec<AgentSlot> = (1..=n as u32).map(|id| AgentSlot::new(r, id)).collect();
    let mut broadcasts = vec![Broadcast::default(); n];
    let mut controls = vec![Controls::default(); n];
    let mut tels = vec![Telemetry::default(); n];
    let mut alive = vec![true; n];
    let mut res = RunResult {
        outcome: Outcome::Completed,
        loop_s: 0.0,
        faults: vec![],
        alive: vec![],
        broadcasts_sent: 0,
        broadcasts_dropped: 0,
    };
    let mut newly_dead: Vec<u32> = Vec::new();
    // Left the consensus terms (announced) and not back yet.
    let mut gone = vec![false; n];
    let mut rejoining: Vec<u32> = Vec::new();
    let t0 = Instant::now();
    for k in 0..=r.steps {
        let t = k as f64 * dt;
        let last = k == r.steps;
        let cmd = s.commands.at(t);
        // Step boundary: the deaths noticed last step leave everybody's consensus now.
        for &d in &newly_dead {
            gone[d as usize - 1] = true;
            for a in agents.iter_mut() {
                a.neighbours.remove(d);
            }
        }
        newly_dead.clear();
        // Restarts: every new controller is built from the membership before this boundary's
        // rejoins, then each rejoin is announced to everybody in id order (the coordinator's).
        rejoining.clear();
        rejoining.extend(restarts.iter().filter(|x| x.step == k).map(|x| x.agent));
        rejoining.sort_unstable();
        for &id in &rejoining {
            let i = id as usize - 1;
            agents[i] = AgentSlot::new(r, id);
            for (j, _) in gone.iter().enumerate().filter(|(_, g)| **g) {
                agents[i].neighbours.remove(j as u32 + 1);
            }
        }
        for &id in &rejoining {
            let i = id as usize - 1;
            gone[i] = false;
            alive[i] = true;
            for (j, a) in agents.iter_mut().enumerate().filter(|(j, _)| *j != i) {
                a.neighbours.restore(id, &r.graph.neighbours[j]);
            }
            if let Some(f) = res.faults.iter_mut().rev().find(|f| f.agent == id) {
                f.rejoined_at_step = Some(k);
            }
        }
        for kill in kills.iter().filter(|x| x.step == k) {
            let i = kill.agent as usize - 1;
            if alive[i] {
                alive[i] = false;
                newly_dead.push(kill.agent);
                res.faults.push(FaultRecord {
                    agent: kill.agent,
                    kind: dstc_core::sim::FaultKind::Killed,
                    at_step: k,
                    detected_at_step: k,
                    detected_after_ms: 0.0,
                    rejoined_at_step: None,
                });
            }
        }
        // Phase 1: every live agent senses its own state and decides its broadcasts.
        let mut violated = None;
        for (i, a) in agents.iter_mut().enumerate() {
            broadcasts[i] = Broadcast::default();
            if !alive[i] {
                continue;
            }
            a.inbox.release(k, &mut a.neighbours);
            match a.controller.sense(k, t, &plant.states()[i], &cmd) {
                Ok(b) => broadcasts[i] = b,
                Err(v) => {
                    violated.get_or_insert((i, v.channel));
                }
            }
        }
        if !last {
            for (i, b) in broadcasts.iter_mut().enumerate() {
                res.broadcasts_sent += b.count() as u64;
                res.broadcasts_dropped += agents[i].drop.apply(b);
            }
            // The others' broadcasts of this step are on the wire even if one agent failed.
            deliver(&mut agents, &broadcasts, rec)?;
            if delay == 0 {
                for a in agents.iter_mut() {
                    a.inbox.release(k, &mut a.neighbours);
                }
            }
        }
        if let Some((i, c)) = violated {
            let d = breakdown(i as u32 + 1, Breakdown::Constraint(c), k, dt);
            return Ok(finish(res, Outcome::Diverged(d), t0, alive));
        }
        // Phase 2: controls from the values held now; the plant's failsafe for orphans.
        for (i, a) in agents.iter_mut().enumerate() {
            if alive[i] {
                let (u, tel) = a.controller.act(&a.neighbours);
                controls[i] = u;
                tels[i] = tel;
            } else {
                (controls[i], tels[i]) = plant.orphan(i, s.failsafe, &cmd, &controls[i]);
            }
        }
        if let Some(i) = controls.iter().position(|u| !u.is_finite()) {
            return Ok(finish(
                res,
                Outcome::Diverged(breakdown(i as u32 + 1, Breakdown::Control, k, dt)),
                t0,
                alive,
            ));
        }
        rec.step(k, plant.states(), &tels, &controls, &alive, last)?;
        if last {
            break;
        }
        plant.step(k, &controls);
        if let Some(i) = plant.states().iter().position(|x| !x.is_finite()) {
            return Ok(finish(
                res,
                Outcome::Diverged(breakdown(i as u32 + 1, Breakdown::State, k + 1, dt)),
                t0,
                alive,
            ));
        }
        if k % 100 == 0 {
            progress(k);
        }
    }
    progress(r.steps);
    Ok(finish(res, Outcome::Completed, t0, alive))
}

fn finish(mut res: RunResult, outcome: Outcome, t0: Instant, alive: Vec<bool>) -> RunResult {
    res.outcome = outcome;
    res.loop_s = t0.elapsed().as_secs_f64();
    res.alive = alive;
    res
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

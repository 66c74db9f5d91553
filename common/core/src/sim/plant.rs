use crate::model::{rk4_step, Controls, Disturbance, RigidBody, UavState};
use crate::scenario::Resolved;

/// The plant of the whole swarm: every UAV's 6-DOF state, integrated by RK4 over one step with
/// the controls held (model.md §2, §13 step 6).
#[derive(Clone, Debug)]
pub struct Plant {
    body: RigidBody,
    dt: f64,
    states: Vec<UavState>,
    /// The states at `t_{k+1}` of the UAVs advanced so far this step (see [`Plant::advance`]).
    next: Vec<UavState>,
    /// Disturbances acting on each UAV.
    disturbances: Vec<Vec<Disturbance>>,
}

impl Plant {
    pub fn new(r: &Resolved) -> Self {
        let s = &r.scenario;
        let disturbances = (1..=s.agents as u32)
            .map(|id| s.disturbances.iter().filter(|d| d.uav == id).cloned().collect())
            .collect();
        Self {
            // Validation guarantees J is positive definite.
            body: RigidBody::new(s.airframe),
            dt: s.dt,
            states: r.initial_states.clone(),
            next: r.initial_states.clone(),
            disturbances,
        }
    }

    pub fn states(&self) -> &[UavState] {
        &self.states
    }

    /// Flies UAV `i`, whose agent is dead, under the failsafe: its controls and row telemetry.
    pub fn orphan(
        &self,
        i: usize,
        kind: crate::scenario::Failsafe,
        cmd: &crate::control::Commands,
        last: &Controls,
    ) -> (Controls, crate::control::Telemetry) {
        let s = &self.states[i];
        (
            super::failsafe_controls(kind, &self.body.params, s, last),
            super::orphan_telemetry(s, cmd),
        )
    }

    /// Advances every UAV from `t_k = k·dt` to `t_{k+1}` under `controls[i]`.
    pub fn step(&mut self, k: u64, controls: &[Controls]) {
        for (i, u) in controls.iter().enumerate() {
            self.advance(k, i, u);
        }
        self.commit();
    }

    /// Integrates UAV `i` alone from `t_k` to `t_{k+1}` under `u`, into the pending states;
    /// [`Plant::states`] stay those of `t_k` until [`Plant::commit`]. The UAVs do not interact
    /// (§2), so advancing each as its control arrives gives the bits of [`Plant::step`]; the
    /// plant process does that to take the RK4 steps off the end of the step.
    pub fn advance(&mut self, k: u64, i: usize, u: &Controls) {
        self.next[i] = rk4_step(
            &self.body,
            &self.states[i],
            u,
            &self.disturbances[i],
            k as f64 * self.dt,
            self.dt,
        );
    }

    /// Makes the pending states current: every UAV must have been advanced since the last
    /// commit (else it would take a stale state).
    pub fn commit(&mut self) {
        std::mem::swap(&mut self.states, &mut self.next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Advancing UAVs one at a time, in any order, gives the bits of a whole step, and the
    /// current states do not move before the commit.
    #[test]
    fn advancing_each_uav_in_any_order_equals_a_step() {
        let r = crate::scenario::Scenario::default().resolve().expect("paper scenario");
        let n = r.scenario.agents;
        let controls: Vec<Controls> = (0..n)
            .map(|i| Controls {
                thrust_n: 20.0 + i as f64,
                surfaces_rad: nalgebra::Vector3::new(0.01, -0.02 * i as f64, 0.005),
            })
            .collect();
        let (mut whole, mut each) = (Plant::new(&r), Plant::new(&r));
        for k in 0..50 {
            whole.step(k, &controls);
            let before = each.states().to_vec();
            for i in (0..n).rev() {
                each.advance(k, i, &controls[i]);
                assert_eq!(each.states(), &before[..]);
            }
            each.commit();
            assert_eq!(whole.states(), each.states(), "step {k}");
            assert_ne!(each.states(), &before[..]);
        }
    }
}

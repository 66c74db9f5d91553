use nalgebra::Matrix3;

use crate::model::{rk4_step, Controls, Disturbance, FixedWingParams, UavState};
use crate::scenario::Resolved;

/// The plant of the whole swarm: every UAV's 6-DOF state, integrated by RK4 over one step with
/// the controls held (spec §2, §13 step 6).
#[derive(Clone, Debug)]
pub struct Plant {
    airframe: FixedWingParams,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    dt: f64,
    states: Vec<UavState>,
    /// Disturbances acting on each UAV.
    disturbances: Vec<Vec<Disturbance>>,
}

impl Plant {
    pub fn new(r: &Resolved) -> Self {
        let s = &r.scenario;
        let inertia = s.airframe.inertia();
        // Validation guarantees J is positive definite.
        let inertia_inv = inertia.try_inverse().unwrap_or_else(Matrix3::identity);
        let disturbances = (1..=s.agents as u32)
            .map(|id| s.disturbances.iter().filter(|d| d.uav == id).cloned().collect())
            .collect();
        Self {
            airframe: s.airframe,
            inertia,
            inertia_inv,
            dt: s.dt,
            states: r.initial_states.clone(),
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
            super::failsafe_controls(kind, &self.airframe, s, last),
            super::orphan_telemetry(s, cmd),
        )
    }

    /// Advances every UAV from `t_k = k·dt` to `t_{k+1}` under `controls[i]`.
    pub fn step(&mut self, k: u64, controls: &[Controls]) {
        let t = k as f64 * self.dt;
        for (i, s) in self.states.iter_mut().enumerate() {
            *s = rk4_step(
                &self.airframe,
                &self.inertia,
                &self.inertia_inv,
                s,
                &controls[i],
                &self.disturbances[i],
                t,
                self.dt,
            );
        }
    }
}

//! The distributed command estimator (model.md §15.1): when only leaders know the command, every
//! other UAV estimates it from what its neighbours broadcast.
//!
//! A follower `i` holds an estimate `ĉ_i` of the four commands `(V_r, φ_r, θ_r, ψ_r)`, starting
//! from the command at t = 0 (known to all before take-off), and moves it toward its
//! neighbours' broadcast estimates:
//!
//! `ĉ̇_i = γ Σ_j a_ij (ĉ_j − ĉ_i)`, Euler with the step `Δt`,
//!
//! where `ĉ_j` is the last estimate neighbour `j` broadcast on that channel (zero-order hold;
//! a neighbour counts from its first broadcast). A leader's estimate is the command itself.
//! The controller tracks `ĉ_i` with the rate `ĉ̇_i` in place of `c` and `ċ`. Each channel's
//! estimate is a triggered signal of its own (its deviation `ĉ_i − c(0)`, by the scenario's
//! mechanism); it travels in that channel's broadcasts.

use serde::{Deserialize, Serialize};

use super::{Commands, NeighbourValues};

/// `[command_estimator]`: who knows the command, and how fast the others follow.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandEstimatorParams {
    /// 1-based ids of the UAVs that know the command.
    pub leaders: Vec<u32>,
    /// `γ` (1/s): gain of the estimate's consensus.
    pub gain_per_s: f64,
}

impl Default for CommandEstimatorParams {
    fn default() -> Self {
        Self {
            leaders: vec![1],
            gain_per_s: 5.0,
        }
    }
}

/// The command estimate of one UAV.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandEstimator {
    gain_per_s: f64,
    dt: f64,
    /// A follower's `ĉ_i` (m/s, deg); `None` for a leader, which tracks the command itself.
    estimate: Option<[f64; 4]>,
    /// `c(0)`, from which the triggered deviations are measured.
    start: [f64; 4],
}

impl CommandEstimator {
    /// The estimator of UAV `id`, whose first step starts from `start` (the command at t = 0).
    pub fn new(p: &CommandEstimatorParams, id: u32, dt: f64, start: &Commands) -> Self {
        let leader = p.leaders.contains(&id);
        Self {
            gain_per_s: p.gain_per_s,
            dt,
            estimate: (!leader).then(|| start.values()),
            start: start.values(),
        }
    }

    pub fn is_leader(&self) -> bool {
        self.estimate.is_none()
    }

    /// `c(0)` per channel: the triggered signal of channel `c` is `ĉ_c − c_c(0)`.
    pub fn start(&self) -> [f64; 4] {
        self.start
    }

    /// The commands to track at this step — what its broadcasts carry — from the true ones (a
    /// leader's) or from the neighbours' held estimates in `nb` (a follower's), then one Euler
    /// step of the estimate.
    pub fn step(&mut self, truth: &Commands, nb: &NeighbourValues) -> Commands {
        let Some(est) = self.estimate.as_mut() else {
            return *truth;
        };
        let mut rate = [0.0; 4];
        for (w, held, heard) in nb.weighted_commands() {
            for c in 0..4 {
                if heard & (1 << c) != 0 {
                    rate[c] += w * (held[c] - est[c]);
                }
            }
        }
        let rate = rate.map(|r| self.gain_per_s * r);
        let cmd = Commands {
            v_ref_mps: est[0],
            v_ref_rate_mps2: rate[0],
            att_ref_deg: [est[1], est[2], est[3]],
            att_ref_rate_dps: [rate[1], rate[2], rate[3]],
        };
        for c in 0..4 {
            est[c] += self.dt * rate[c];
        }
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Broadcast;

    fn cmd(v: f64) -> Commands {
        Commands {
            v_ref_mps: v,
            att_ref_deg: [1.0, 2.0, 3.0],
            ..Commands::default()
        }
    }

    #[test]
    fn a_leader_tracks_the_command_itself() {
        let p = CommandEstimatorParams::default();
        let mut e = CommandEstimator::new(&p, 1, 0.01, &cmd(45.0));
        let nb = NeighbourValues::new(&[(2, 1.0)]);
        assert!(e.is_leader());
        assert_eq!(e.step(&cmd(50.0), &nb), cmd(50.0));
        assert_eq!(e.start()[0], 45.0);
    }

    #[test]
    fn a_follower_moves_toward_what_its_neighbours_broadcast() {
        let p = CommandEstimatorParams {
            leaders: vec![1],
            gain_per_s: 2.0,
        };
        let mut e = CommandEstimator::new(&p, 2, 0.1, &cmd(45.0));
        let mut nb = NeighbourValues::new(&[(1, 1.0), (3, 0.5)]);
        // Nothing heard: the estimate holds the start command, rate 0, whatever the truth.
        let c = e.step(&cmd(99.0), &nb);
        assert_eq!((c.v_ref_mps, c.v_ref_rate_mps2), (45.0, 0.0));
        // UAV 1 broadcasts 55 on the velocity channel only: rate γ·1·(55 − 45) = 20.
        nb.apply(&Broadcast {
            uav: 1,
            step: 1,
            mask: 1,
            values: [0.0; 4],
            command: Some([55.0, 0.0, 0.0, 0.0]),
        });
        let c = e.step(&cmd(99.0), &nb);
        assert_eq!((c.v_ref_mps, c.v_ref_rate_mps2), (45.0, 20.0));
        assert_eq!(c.att_ref_rate_dps, [0.0; 3], "channels not heard stay");
        let c = e.step(&cmd(99.0), &nb);
        assert_eq!(c.v_ref_mps, 47.0);
        assert!((c.v_ref_rate_mps2 - 16.0).abs() < 1e-12);
    }
}

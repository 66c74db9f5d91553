use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{invalid, ScenarioError};
use crate::model::UavState;
use crate::D2R;
use nalgebra::Vector3;

/// Initial condition of one UAV (model.md §10): body velocity `[V, 0, 0]` (α = β = 0), Euler
/// angles, NED position, zero rates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialCondition {
    /// Initial airspeed (m/s).
    pub speed_mps: f64,
    /// `[φ, θ, ψ]` (deg).
    pub euler_deg: [f64; 3],
    /// NED position (m).
    pub pos_ned_m: [f64; 3],
}

impl InitialCondition {
    /// The paper's three UAVs (§10; positions chosen as a V formation).
    pub fn paper() -> [Self; 3] {
        [
            Self {
                speed_mps: 40.0,
                euler_deg: [0.5, 0.0, 0.5],
                pos_ned_m: [0.0, 0.0, -100.0],
            },
            Self {
                speed_mps: 42.0,
                euler_deg: [0.0, 0.8, 0.0],
                pos_ned_m: [-20.0, -20.0, -100.0],
            },
            Self {
                speed_mps: 38.0,
                euler_deg: [1.0, 0.4, 0.0],
                pos_ned_m: [-20.0, 20.0, -100.0],
            },
        ]
    }

    /// Seeded initial conditions for N ≠ 3, in the spirit of the paper's: speed uniform in
    /// [38, 42] m/s, each Euler angle uniform in [0, 1]°, positions on a V formation (UAV 1
    /// leads; UAV i sits in row ⌈(i−1)/2⌉, alternating left/right, 20 m apart in x and y).
    pub fn generate(n: usize, seed: u64) -> Vec<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1C0D_E5EE_D000_0001);
        (0..n)
            .map(|i| {
                let row = i.div_ceil(2) as f64;
                let side = if i % 2 == 1 { -1.0 } else { 1.0 };
                Self {
                    speed_mps: rng.gen_range(38.0..=42.0),
                    euler_deg: [
                        rng.gen_range(0.0..=1.0),
                        rng.gen_range(0.0..=1.0),
                        rng.gen_range(0.0..=1.0),
                    ],
                    pos_ned_m: [-20.0 * row, side * 20.0 * row, -100.0],
                }
            })
            .collect()
    }

    pub(super) fn validate(&self, i: usize) -> Result<(), ScenarioError> {
        if !(self.speed_mps.is_finite() && self.speed_mps > 0.0) {
            return Err(invalid(
                format!("initial[{i}].speed_mps"),
                format!("must be > 0 and finite (got {})", self.speed_mps),
            ));
        }
        if !self
            .euler_deg
            .iter()
            .chain(self.pos_ned_m.iter())
            .all(|x| x.is_finite())
        {
            return Err(invalid(
                format!("initial[{i}]"),
                "euler_deg and pos_ned_m must be finite",
            ));
        }
        if self.euler_deg[1].abs() >= 90.0 {
            return Err(invalid(
                format!("initial[{i}].euler_deg"),
                "pitch must be inside (−90°, 90°)",
            ));
        }
        Ok(())
    }

    pub fn state(&self) -> UavState {
        UavState {
            pos_ned_m: Vector3::from(self.pos_ned_m),
            vel_body_mps: Vector3::new(self.speed_mps, 0.0, 0.0),
            euler_rad: Vector3::from(self.euler_deg) * D2R,
            rates_body_radps: Vector3::zeros(),
        }
    }
}

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::math;

/// Which equation of motion a [`Disturbance`] enters (model.md §2.2, §2.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DisturbanceLayer {
    /// `d_ω` (rad/s²), added to `ω̇`.
    Omega,
    /// `d_v` (m/s²), added to `v̇` (body frame).
    Velocity,
}

/// A sinusoidal disturbance `d_a(t) = scale · amplitude_a · cos(freq_a · t)` on one UAV,
/// active for `start_s ≤ t ≤ end_s` and evaluated at the RK4 stage times (model.md §10).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// 1-based UAV id.
    pub uav: u32,
    pub layer: DisturbanceLayer,
    pub start_s: f64,
    pub end_s: f64,
    /// Per-axis amplitude (rad/s² for `omega`, m/s² for `velocity`), body axes.
    pub amplitude: [f64; 3],
    /// Per-axis angular frequency (rad/s).
    pub freq_radps: [f64; 3],
    /// Multiplies the amplitude (1 = the paper's).
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

impl Disturbance {
    /// The paper's `d_ω = [0.1 cos 3t, 0.2 cos t, 0.4 cos 5t]` on UAV 2 for 18 ≤ t ≤ 20 s.
    pub fn paper() -> Self {
        Self {
            uav: 2,
            layer: DisturbanceLayer::Omega,
            start_s: 18.0,
            end_s: 20.0,
            amplitude: [0.1, 0.2, 0.4],
            freq_radps: [3.0, 1.0, 5.0],
            scale: 1.0,
        }
    }

    /// Value at `t` (zero outside the window).
    #[inline]
    pub fn at(&self, t: f64) -> Vector3<f64> {
        if t < self.start_s || t > self.end_s {
            return Vector3::zeros();
        }
        let s = self.scale;
        Vector3::new(
            s * self.amplitude[0] * math::cos(self.freq_radps[0] * t),
            s * self.amplitude[1] * math::cos(self.freq_radps[1] * t),
            s * self.amplitude[2] * math::cos(self.freq_radps[2] * t),
        )
    }
}

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The 12 states of one UAV (model.md §2.1): NED position, body velocity, ZYX Euler angles, body
/// rates. SI units and radians.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UavState {
    /// `I = [x, y, z]` in the NED frame (m).
    pub pos_ned_m: Vector3<f64>,
    /// `v = [u, v, w]` in the body frame (m/s).
    pub vel_body_mps: Vector3<f64>,
    /// `φ = [φ, θ, ψ]` ZYX Euler angles (rad).
    pub euler_rad: Vector3<f64>,
    /// `ω = [p, q, r]` body rates (rad/s).
    pub rates_body_radps: Vector3<f64>,
}

impl UavState {
    /// The state as `[x, y, z, u, v, w, φ, θ, ψ, p, q, r]` — the order of `trajectory.csv`.
    pub fn to_array(&self) -> [f64; 12] {
        let mut a = [0.0; 12];
        a[0..3].copy_from_slice(self.pos_ned_m.as_slice());
        a[3..6].copy_from_slice(self.vel_body_mps.as_slice());
        a[6..9].copy_from_slice(self.euler_rad.as_slice());
        a[9..12].copy_from_slice(self.rates_body_radps.as_slice());
        a
    }

    /// Inverse of [`UavState::to_array`].
    pub fn from_array(a: &[f64; 12]) -> Self {
        Self {
            pos_ned_m: Vector3::new(a[0], a[1], a[2]),
            vel_body_mps: Vector3::new(a[3], a[4], a[5]),
            euler_rad: Vector3::new(a[6], a[7], a[8]),
            rates_body_radps: Vector3::new(a[9], a[10], a[11]),
        }
    }

    /// Airspeed `V = ‖v‖` (m/s); no wind, so it equals ground speed (§2.3).
    pub fn airspeed_mps(&self) -> f64 {
        self.vel_body_mps.norm()
    }

    /// True when every state is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }

    fn axpy(&self, h: f64, d: &StateDerivative) -> Self {
        Self {
            pos_ned_m: self.pos_ned_m + d.pos_ned_m * h,
            vel_body_mps: self.vel_body_mps + d.vel_body_mps * h,
            euler_rad: self.euler_rad + d.euler_rad * h,
            rates_body_radps: self.rates_body_radps + d.rates_body_radps * h,
        }
    }

    pub(crate) fn stage(&self, h: f64, d: &StateDerivative) -> Self {
        self.axpy(h, d)
    }
}

/// Time derivative of a [`UavState`], same layout and units per second.
pub type StateDerivative = UavState;

/// Plant inputs (model.md §2.1), held constant over one step (zero-order hold, §1.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Controls {
    /// Thrust `P_x` along body x (N).
    pub thrust_n: f64,
    /// Surfaces `δ = [δa, δe, δr]` (rad).
    pub surfaces_rad: Vector3<f64>,
}

impl Controls {
    /// True when every input is finite.
    pub fn is_finite(&self) -> bool {
        self.thrust_n.is_finite() && self.surfaces_rad.iter().all(|x| x.is_finite())
    }
}

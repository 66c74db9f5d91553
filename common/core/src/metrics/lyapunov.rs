//! The computable part of the paper's Lyapunov candidates (Fig. 4b,c), per UAV and summed over
//! the swarm.
//!
//! The candidates are `L₂ = ½Συ_V² + ½ΣΦ̃_V² + Σζ_V` (velocity layer) and
//! `L₄ = ½Σ|υ_φ|² + ½Σ|e_ω|² + ½ΣΦ̃_ω² + Σζ_ω` (attitude layer). `Φ̃ = Φ − Φ̂` needs the unknown
//! ideal weight `Φ` and ζ is internal to the trigger, so what can be computed from a run's
//! telemetry is, summed over the live UAVs:
//! * `velocity` = ½ Σᵢ υ_V,i²,  `attitude` = ½ Σᵢ (|υ_φ,i|² + |e_ω,i|²)  (υ dimensionless, e_ω deg/s);
//! * the same with the shifted errors E instead of υ (m/s, deg), which shows the prescribed-time
//!   convergence that υ ≈ 0 (it starts at 0 by the initial-value shift, §5.1) hides.

/// The telemetry columns (as `trajectory.csv` names them) the sums read, in the order
/// [`terms`] expects.
pub const COLUMNS: [&str; 11] = [
    "upsilon_velocity",
    "E_velocity",
    "upsilon_roll",
    "upsilon_pitch",
    "upsilon_yaw",
    "E_roll",
    "E_pitch",
    "E_yaw",
    "e_omega_p",
    "e_omega_q",
    "e_omega_r",
];

/// The four curves (or their per-step sums).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LyapunovSums<T> {
    /// ½ Σ υ_V².
    pub velocity: T,
    /// ½ Σ E_V² (m²/s²).
    pub velocity_shifted: T,
    /// ½ Σ (|υ_φ|² + |e_ω|²).
    pub attitude: T,
    /// ½ Σ (|E_φ|² + |e_ω|²).
    pub attitude_shifted: T,
}

impl<T> LyapunovSums<T> {
    pub fn from_fn(mut f: impl FnMut() -> T) -> Self {
        Self {
            velocity: f(),
            velocity_shifted: f(),
            attitude: f(),
            attitude_shifted: f(),
        }
    }
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> LyapunovSums<U> {
        LyapunovSums {
            velocity: f(self.velocity),
            velocity_shifted: f(self.velocity_shifted),
            attitude: f(self.attitude),
            attitude_shifted: f(self.attitude_shifted),
        }
    }
    pub fn zip_mut<U>(&mut self, o: &LyapunovSums<U>, mut f: impl FnMut(&mut T, &U)) {
        f(&mut self.velocity, &o.velocity);
        f(&mut self.velocity_shifted, &o.velocity_shifted);
        f(&mut self.attitude, &o.attitude);
        f(&mut self.attitude_shifted, &o.attitude_shifted);
    }
}

impl LyapunovSums<f64> {
    /// Adds one UAV's terms; a non-finite term (a dead UAV's NaN) is left out.
    pub fn add(&mut self, o: &LyapunovSums<f64>) {
        self.zip_mut(o, |a, b| {
            if b.is_finite() {
                *a += b;
            }
        });
    }
}

/// One UAV's terms from its values of [`COLUMNS`].
pub fn terms(v: &[f64; 11]) -> LyapunovSums<f64> {
    let sq = |s: &[f64]| 0.5 * s.iter().map(|x| x * x).sum::<f64>();
    let rates = sq(&v[8..11]);
    LyapunovSums {
        velocity: sq(&v[0..1]),
        velocity_shifted: sq(&v[1..2]),
        attitude: sq(&v[2..5]) + rates,
        attitude_shifted: sq(&v[5..8]) + rates,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lyapunov_terms_follow_the_candidates() {
        let v = [2.0, 3.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 1.0, 0.0, 1.0];
        let t = terms(&v);
        assert_eq!(t.velocity, 2.0);
        assert_eq!(t.velocity_shifted, 4.5);
        assert_eq!(t.attitude, 0.5 * 3.0 + 1.0);
        assert_eq!(t.attitude_shifted, 0.5 * 12.0 + 1.0);
    }

    #[test]
    fn lyapunov_sum_skips_dead_uavs() {
        let mut s = LyapunovSums::default();
        s.add(&terms(&[1.0; 11]));
        let mut dead = [f64::NAN; 11];
        dead[0] = 2.0;
        s.add(&terms(&dead));
        assert_eq!(s.velocity, 0.5 + 2.0);
        assert_eq!(s.attitude, 3.0);
    }
}

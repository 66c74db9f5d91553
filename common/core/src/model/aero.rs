use nalgebra::{Matrix3, Vector3};

use super::{FixedWingParams, UavState};
use crate::math;

/// Air data of §2.3: airspeed, angle of attack, sideslip, dynamic pressure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirData {
    /// `V = ‖v‖` (m/s).
    pub airspeed_mps: f64,
    /// `α = atan2(w, u)` (rad).
    pub alpha_rad: f64,
    /// `β = asin(v / V)` (rad).
    pub beta_rad: f64,
    /// `q̄ = ½ρV²` (Pa).
    pub qbar_pa: f64,
}

impl AirData {
    pub fn of(p: &FixedWingParams, s: &UavState) -> Self {
        Self::with_trig(p, s).0
    }

    /// The air data and `(sin α, cos α, sin β, cos β)`, taken from the velocity components
    /// (`cos β = √(u²+w²)/V`, `sin α = w/√(u²+w²)`, …) instead of a `sincos` of each angle:
    /// the same values to rounding, and two `sincos` fewer per evaluation (five evaluations
    /// per UAV and step).
    #[inline]
    pub fn with_trig(p: &FixedWingParams, s: &UavState) -> (Self, [f64; 4]) {
        let v = &s.vel_body_mps;
        let airspeed = v.norm();
        let (alpha, beta, trig) = if airspeed > 0.0 {
            let sb = (v.y / airspeed).clamp(-1.0, 1.0);
            let r = (v.x * v.x + v.z * v.z).sqrt();
            let (sa, ca) = if r > 0.0 { (v.z / r, v.x / r) } else { (0.0, 1.0) };
            (math::atan2(v.z, v.x), math::asin(sb), [sa, ca, sb, r / airspeed])
        } else {
            (0.0, 0.0, [0.0, 1.0, 0.0, 1.0])
        };
        let air = Self {
            airspeed_mps: airspeed,
            alpha_rad: alpha,
            beta_rad: beta,
            qbar_pa: 0.5 * p.rho_kgpm3 * airspeed * airspeed,
        };
        (air, trig)
    }
}

/// Aerodynamic force and moments of §2.4–§2.5 (P3, P4, P6–P12), body frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aerodynamics {
    pub air: AirData,
    /// `F_a = q̄S R₃ᵀ(α,β) [−C_D, C_Y, −C_L]ᵀ` (N, body frame).
    pub force_body_n: Vector3<f64>,
    /// `N_b = q̄S [b K_l, c̄ K_m, b K_n]ᵀ` (N·m, body frame) — moments without surfaces.
    pub moment_body_nm: Vector3<f64>,
    /// `C(q̄)`: moment per radian of `[δa, δe, δr]` (N·m/rad).
    pub control_effectiveness: Matrix3<f64>,
}

impl Aerodynamics {
    pub fn of(p: &FixedWingParams, s: &UavState) -> Self {
        let (air, [sa, ca, sb, cb]) = AirData::with_trig(p, s);
        let qs = air.qbar_pa * p.wing_area_m2;
        let c_l = p.c_l0 + p.c_l_alpha * air.alpha_rad;
        let c_d = p.c_d0;
        let c_y = p.c_y_beta * air.beta_rad;
        // Wind-axis force [−C_D, C_Y, −C_L], rotated back with R₃ᵀ (columns of R₃ᵀ = rows of R₃).
        let fw = Vector3::new(-c_d, c_y, -c_l);
        let force = Vector3::new(
            ca * cb * fw.x - ca * sb * fw.y - sa * fw.z,
            sb * fw.x + cb * fw.y,
            sa * cb * fw.x - sa * sb * fw.y + ca * fw.z,
        ) * qs;

        let w = &s.rates_body_radps;
        let (kb, kc) = if air.airspeed_mps > 0.0 {
            (
                p.span_m / (2.0 * air.airspeed_mps),
                p.chord_m / (2.0 * air.airspeed_mps),
            )
        } else {
            (0.0, 0.0)
        };
        let k_l = p.c_roll0 + p.c_roll_beta * air.beta_rad + kb * (p.c_roll_p * w.x + p.c_roll_r * w.z);
        let k_m = p.c_m0 + p.c_m_alpha * air.alpha_rad + kc * p.c_m_q * w.y;
        let k_n = p.c_n0 + p.c_n_beta * air.beta_rad + kb * (p.c_n_p * w.x + p.c_n_r * w.z);
        let moment = Vector3::new(p.span_m * k_l, p.chord_m * k_m, p.span_m * k_n) * qs;
        let b = p.span_m;
        let control = Matrix3::new(
            b * p.c_roll_da,
            0.0,
            b * p.c_roll_dr, //
            0.0,
            p.chord_m * p.c_m_de,
            0.0, //
            b * p.c_n_da,
            0.0,
            b * p.c_n_dr,
        ) * qs;
        Self {
            air,
            force_body_n: force,
            moment_body_nm: moment,
            control_effectiveness: control,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn moving(u: f64, v: f64, w: f64) -> UavState {
        let mut a = [0.0; 12];
        a[3..6].copy_from_slice(&[u, v, w]);
        UavState::from_array(&a)
    }

    proptest! {
        /// The trig taken from the velocity components is that of α = atan2(w, u) and
        /// β = asin(v/V) to within rounding, in every quadrant.
        #[test]
        fn trig_from_components_matches_the_angles(
            u in -40.0f64..40.0, v in -40.0f64..40.0, w in -40.0f64..40.0,
        ) {
            let p = FixedWingParams::default();
            let s = moving(u, v, w);
            let (air, [sa, ca, sb, cb]) = AirData::with_trig(&p, &s);
            prop_assume!(air.airspeed_mps > 1e-6);
            let (sa0, ca0) = math::sin_cos(air.alpha_rad);
            let (sb0, cb0) = math::sin_cos(air.beta_rad);
            for (got, want) in [(sa, sa0), (ca, ca0), (sb, sb0), (cb, cb0)] {
                prop_assert!((got - want).abs() < 1e-12, "{got} vs {want}");
            }
        }
    }

    #[test]
    fn zero_airspeed_and_pure_sideslip_are_defined() {
        let p = FixedWingParams::default();
        let still = moving(0.0, 0.0, 0.0);
        assert_eq!(AirData::with_trig(&p, &still).1, [0.0, 1.0, 0.0, 1.0]);
        let side = moving(0.0, 5.0, 0.0);
        let (air, trig) = AirData::with_trig(&p, &side);
        assert_eq!((air.alpha_rad, air.beta_rad), (0.0, std::f64::consts::FRAC_PI_2));
        assert_eq!(trig, [0.0, 1.0, 1.0, 0.0]);
    }
}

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
        let v = &s.vel_body_mps;
        let airspeed = v.norm();
        let (alpha, beta) = if airspeed > 0.0 {
            (math::atan2(v.z, v.x), math::asin((v.y / airspeed).clamp(-1.0, 1.0)))
        } else {
            (0.0, 0.0)
        };
        Self {
            airspeed_mps: airspeed,
            alpha_rad: alpha,
            beta_rad: beta,
            qbar_pa: 0.5 * p.rho_kgpm3 * airspeed * airspeed,
        }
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
        let air = AirData::of(p, s);
        let (sa, ca) = math::sin_cos(air.alpha_rad);
        let (sb, cb) = math::sin_cos(air.beta_rad);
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

use nalgebra::{Matrix3, Vector3};

use super::{Aerodynamics, Controls, Disturbance, DisturbanceLayer, FixedWingParams, StateDerivative, UavState};
use crate::math;

/// `sin` and `cos` of roll φ and pitch θ, computed once per state for `R₁`, `R₂`, `R₂⁻¹` and
/// gravity in the body frame: `sincos` was 23 % of the in-process paper run when each of them
/// took its own.
#[derive(Clone, Copy, Debug)]
pub struct RollPitchTrig {
    pub sin_roll: f64,
    pub cos_roll: f64,
    pub sin_pitch: f64,
    pub cos_pitch: f64,
}

impl RollPitchTrig {
    pub fn of(euler_rad: &Vector3<f64>) -> Self {
        let (sin_roll, cos_roll) = math::sin_cos(euler_rad.x);
        let (sin_pitch, cos_pitch) = math::sin_cos(euler_rad.y);
        Self {
            sin_roll,
            cos_roll,
            sin_pitch,
            cos_pitch,
        }
    }

    /// `R₁ᵀ g`: gravity `[0, 0, g]` (NED) in the body frame (model.md §2.2).
    pub fn gravity_body(&self, gravity_mps2: f64) -> Vector3<f64> {
        let (sf, cf, st, ct) = (self.sin_roll, self.cos_roll, self.sin_pitch, self.cos_pitch);
        Vector3::new(-st, ct * sf, ct * cf) * gravity_mps2
    }

    /// `R₁(φ)` with yaw `ψ`: body → NED rotation, ZYX Euler angles (model.md §2.2).
    pub fn r1_body_to_ned(&self, yaw_rad: f64) -> Matrix3<f64> {
        let (sf, cf, st, ct) = (self.sin_roll, self.cos_roll, self.sin_pitch, self.cos_pitch);
        let (sp, cp) = math::sin_cos(yaw_rad);
        Matrix3::new(
            cp * ct,
            cp * st * sf - sp * cf,
            cp * st * cf + sp * sf, //
            sp * ct,
            sp * st * sf + cp * cf,
            sp * st * cf - cp * sf, //
            -st,
            ct * sf,
            ct * cf,
        )
    }

    /// `R₂(φ)`: Euler-angle rates → body rates, `ω = R₂ φ̇` (model.md §2.5).
    pub fn r2_euler_to_rates(&self) -> Matrix3<f64> {
        let (sf, cf, st, ct) = (self.sin_roll, self.cos_roll, self.sin_pitch, self.cos_pitch);
        Matrix3::new(
            1.0,
            0.0,
            -st, //
            0.0,
            cf,
            sf * ct, //
            0.0,
            -sf,
            cf * ct,
        )
    }

    /// `R₂⁻¹(φ)`: body rates → Euler-angle rates, `φ̇ = R₂⁻¹ ω` (model.md §2.5).
    pub fn r2_inv_rates_to_euler(&self) -> Matrix3<f64> {
        let (sf, cf, st, ct) = (self.sin_roll, self.cos_roll, self.sin_pitch, self.cos_pitch);
        let tt = st / ct;
        Matrix3::new(
            1.0,
            sf * tt,
            cf * tt, //
            0.0,
            cf,
            -sf, //
            0.0,
            sf / ct,
            cf / ct,
        )
    }
}

/// Right-hand side of P1, P2, P6 and the moment equation (model.md §2.2, §2.5):
/// `İ = R₁v`, `v̇ = −ω×v + [P_x/m,0,0] + R₁ᵀg + F_a/m + d_v`, `φ̇ = R₂⁻¹ω`,
/// `ω̇ = J⁻¹(−ω×Jω + N_b + C(q̄)δ) + d_ω`.
pub fn derivative(
    p: &FixedWingParams,
    j: &Matrix3<f64>,
    j_inv: &Matrix3<f64>,
    s: &UavState,
    u: &Controls,
    d_v: &Vector3<f64>,
    d_omega: &Vector3<f64>,
) -> StateDerivative {
    let aero = Aerodynamics::of(p, s);
    let trig = RollPitchTrig::of(&s.euler_rad);
    let g_body = trig.gravity_body(p.gravity_mps2);
    let w = &s.rates_body_radps;
    let v = &s.vel_body_mps;
    let vel_dot =
        -w.cross(v) + Vector3::new(u.thrust_n / p.mass_kg, 0.0, 0.0) + g_body + aero.force_body_n / p.mass_kg + d_v;
    let jw = j * w;
    let moment = -w.cross(&jw) + aero.moment_body_nm + aero.control_effectiveness * u.surfaces_rad;
    let rates_dot = j_inv * moment + d_omega;
    StateDerivative {
        pos_ned_m: trig.r1_body_to_ned(s.euler_rad.z) * v,
        vel_body_mps: vel_dot,
        euler_rad: trig.r2_inv_rates_to_euler() * w,
        rates_body_radps: rates_dot,
    }
}

/// Sum of the disturbances acting on `uav` at time `t`: `(d_v, d_ω)`.
#[inline]
fn disturbance_at(dist: &[Disturbance], t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let mut d_v = Vector3::zeros();
    let mut d_w = Vector3::zeros();
    for d in dist {
        match d.layer {
            DisturbanceLayer::Velocity => d_v += d.at(t),
            DisturbanceLayer::Omega => d_w += d.at(t),
        }
    }
    (d_v, d_w)
}

/// A rigid airframe: its Table-1 parameters and its inertia tensor `J` (body frame, kg·m²)
/// with `J⁻¹`, computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    pub params: FixedWingParams,
    pub inertia: Matrix3<f64>,
    pub inertia_inv: Matrix3<f64>,
}

impl RigidBody {
    /// The body of `params`; a singular `J` (refused by scenario validation) inverts to the
    /// identity rather than to NaN.
    pub fn new(params: FixedWingParams) -> Self {
        let inertia = params.inertia();
        let inertia_inv = inertia.try_inverse().unwrap_or_else(Matrix3::identity);
        Self {
            params,
            inertia,
            inertia_inv,
        }
    }
}

/// One classical RK4 step over `[t, t + dt]` with the controls held (zero-order hold, §1.4) and
/// the disturbances evaluated at the stage times `t, t + dt/2, t + dt/2, t + dt` (§10).
/// `dist` must hold only the disturbances acting on this UAV.
pub fn rk4_step(body: &RigidBody, s: &UavState, u: &Controls, dist: &[Disturbance], t: f64, dt: f64) -> UavState {
    let (p, j, j_inv) = (&body.params, &body.inertia, &body.inertia_inv);
    let h2 = 0.5 * dt;
    let (dv0, dw0) = disturbance_at(dist, t);
    let (dvm, dwm) = disturbance_at(dist, t + h2);
    let (dv1, dw1) = disturbance_at(dist, t + dt);
    let k1 = derivative(p, j, j_inv, s, u, &dv0, &dw0);
    let k2 = derivative(p, j, j_inv, &s.stage(h2, &k1), u, &dvm, &dwm);
    let k3 = derivative(p, j, j_inv, &s.stage(h2, &k2), u, &dvm, &dwm);
    let k4 = derivative(p, j, j_inv, &s.stage(dt, &k3), u, &dv1, &dw1);
    let c = dt / 6.0;
    UavState {
        pos_ned_m: s.pos_ned_m + (k1.pos_ned_m + 2.0 * k2.pos_ned_m + 2.0 * k3.pos_ned_m + k4.pos_ned_m) * c,
        vel_body_mps: s.vel_body_mps
            + (k1.vel_body_mps + 2.0 * k2.vel_body_mps + 2.0 * k3.vel_body_mps + k4.vel_body_mps) * c,
        euler_rad: s.euler_rad + (k1.euler_rad + 2.0 * k2.euler_rad + 2.0 * k3.euler_rad + k4.euler_rad) * c,
        rates_body_radps: s.rates_body_radps
            + (k1.rates_body_radps + 2.0 * k2.rates_body_radps + 2.0 * k3.rates_body_radps + k4.rates_body_radps) * c,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r1_is_orthonormal_with_unit_determinant() {
        for &(f, t, p) in &[(0.1, -0.4, 2.0), (1.2, 0.7, -2.9), (-0.5, 1.3, 0.3)] {
            let r = RollPitchTrig::of(&Vector3::new(f, t, p)).r1_body_to_ned(p);
            let err = (r.transpose() * r - Matrix3::identity()).abs().max();
            assert!(err < 1e-14, "RᵀR − I = {err}");
            assert!((r.determinant() - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn r2_inverse_is_inverse() {
        let trig = RollPitchTrig::of(&Vector3::new(0.3, -0.6, 1.0));
        let err = (trig.r2_euler_to_rates() * trig.r2_inv_rates_to_euler() - Matrix3::identity())
            .abs()
            .max();
        assert!(err < 1e-14);
    }

    #[test]
    fn aero_force_is_pure_drag_along_velocity() {
        // vᵀF_a = −V q̄ S C_D (model.md §2.4) for any α, β.
        let p = FixedWingParams::default();
        let s = UavState {
            pos_ned_m: Vector3::zeros(),
            vel_body_mps: Vector3::new(40.0, 2.0, 3.0),
            euler_rad: Vector3::zeros(),
            rates_body_radps: Vector3::new(0.1, 0.0, -0.1),
        };
        let a = Aerodynamics::of(&p, &s);
        let lhs = s.vel_body_mps.dot(&a.force_body_n);
        let rhs = -a.air.airspeed_mps * a.air.qbar_pa * p.wing_area_m2 * p.c_d0;
        assert!((lhs - rhs).abs() < 1e-9 * rhs.abs(), "{lhs} vs {rhs}");
    }

    /// RK4 is 4th order: halving dt shrinks the error ≈ 16× on a smooth manoeuvre.
    #[test]
    fn rk4_error_shrinks_sixteenfold_when_dt_halves() {
        let body = RigidBody::new(FixedWingParams::default());
        let s0 = UavState {
            pos_ned_m: Vector3::new(0.0, 0.0, -100.0),
            vel_body_mps: Vector3::new(40.0, 0.5, 1.0),
            euler_rad: Vector3::new(0.05, 0.02, 0.1),
            rates_body_radps: Vector3::new(0.05, -0.02, 0.03),
        };
        let u = Controls {
            thrust_n: 900.0,
            surfaces_rad: Vector3::new(0.01, -0.02, 0.005),
        };
        let dist = [Disturbance::paper()];
        let run = |dt: f64, steps: usize| {
            let mut s = s0;
            for k in 0..steps {
                s = rk4_step(&body, &s, &u, &dist, 18.0 + k as f64 * dt, dt);
            }
            s
        };
        let horizon = 1.0;
        let reference = run(horizon / 3200.0, 3200);
        let err = |s: UavState| {
            let (a, b) = (s.to_array(), reference.to_array());
            a.iter().zip(b.iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
        };
        let e1 = err(run(horizon / 50.0, 50));
        let e2 = err(run(horizon / 100.0, 100));
        let ratio = e1 / e2;
        assert!((12.0..20.0).contains(&ratio), "error ratio {ratio} ({e1} / {e2})");
    }
}

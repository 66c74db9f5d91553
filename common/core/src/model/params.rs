use serde::{Deserialize, Serialize};

/// Airframe parameters of Table 1 (model.md §2.6), identical for every UAV.
///
/// `j_xx`, `j_yy`, `j_zz` are **chosen** (deviation D1): Table 1 gives only `J_xz`. The
/// controller cancels `J` exactly, so closed-loop results hardly depend on them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixedWingParams {
    /// Mass `m` (kg).
    pub mass_kg: f64,
    /// Wing span `b` (m).
    pub span_m: f64,
    /// Wing area `S` (m²).
    pub wing_area_m2: f64,
    /// Mean aerodynamic chord `c̄` (m).
    pub chord_m: f64,
    /// Air density `ρ` (kg/m³).
    pub rho_kgpm3: f64,
    /// Gravity `g` (m/s²), acting along NED +z.
    pub gravity_mps2: f64,
    /// Roll inertia `J_xx` (kg·m²) — chosen, D1.
    pub j_xx: f64,
    /// Pitch inertia `J_yy` (kg·m²) — chosen, D1.
    pub j_yy: f64,
    /// Yaw inertia `J_zz` (kg·m²) — chosen, D1.
    pub j_zz: f64,
    /// Product of inertia `J_xz` (kg·m²); enters `J` as `−J_xz` (D2).
    pub j_xz: f64,
    pub c_l0: f64,
    /// Lift slope (1/rad).
    pub c_l_alpha: f64,
    pub c_d0: f64,
    /// Side-force slope (1/rad).
    pub c_y_beta: f64,
    /// Rolling moment coefficients (`C_l0`, `C_lβ`, `C_lp`, `C_lr`, `C_lδa`, `C_lδr`).
    pub c_roll0: f64,
    pub c_roll_beta: f64,
    pub c_roll_p: f64,
    pub c_roll_r: f64,
    pub c_roll_da: f64,
    pub c_roll_dr: f64,
    /// Pitching moment coefficients (`C_m0`, `C_mα`, `C_mq`, `C_mδe`).
    pub c_m0: f64,
    pub c_m_alpha: f64,
    pub c_m_q: f64,
    pub c_m_de: f64,
    /// Yawing moment coefficients (`C_n0`, `C_nβ`, `C_np`, `C_nr`, `C_nδa`, `C_nδr`).
    pub c_n0: f64,
    pub c_n_beta: f64,
    pub c_n_p: f64,
    pub c_n_r: f64,
    pub c_n_da: f64,
    pub c_n_dr: f64,
}

impl Default for FixedWingParams {
    fn default() -> Self {
        Self {
            mass_kg: 20.64,
            span_m: 1.96,
            wing_area_m2: 1.37,
            chord_m: 0.76,
            rho_kgpm3: 1.29,
            gravity_mps2: 9.8,
            j_xx: 2.0,
            j_yy: 2.5,
            j_zz: 3.8,
            j_xz: 0.59,
            c_l0: 0.1,
            c_l_alpha: 0.25,
            c_d0: 0.5,
            c_y_beta: -0.1,
            c_roll0: -0.001,
            c_roll_beta: -0.038,
            c_roll_p: -0.213,
            c_roll_r: 0.114,
            c_roll_da: -0.056,
            c_roll_dr: 0.014,
            c_m0: 0.022,
            c_m_alpha: -0.473,
            c_m_q: -3.449,
            c_m_de: -0.364,
            c_n0: 0.022,
            c_n_beta: 0.036,
            c_n_p: -0.151,
            c_n_r: -0.195,
            c_n_da: -0.036,
            c_n_dr: -0.055,
        }
    }
}

impl FixedWingParams {
    /// Inertia matrix `J` (kg·m², body frame) with the standard `−J_xz` coupling (§2.5, D2).
    pub fn inertia(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(
            self.j_xx, 0.0, -self.j_xz, //
            0.0, self.j_yy, 0.0, //
            -self.j_xz, 0.0, self.j_zz,
        )
    }
}

//! `swarm scenario print`: the full default scenario as commented TOML.

use std::fmt::Write;

use super::{InitialCondition, Scenario};
use crate::trigger::{ParamTable, Registry};

/// Unit and docs/model.md section of every key, by dotted path (array-of-table entries use `[]`).
const DOCS: &[(&str, &str)] = &[
    ("name", "label used in run directories and reports"),
    ("agents", "number of UAVs, 1 ≤ N ≤ 100000 (§10: 3)"),
    ("dt", "s — fixed step Δt, ZOH controls, RK4 plant (§1.4)"),
    ("t_end", "s — horizon; Table 2 uses 30 s (§11.3)"),
    ("seed", "seeds random graphs and generated initial conditions"),
    ("comm_delay_steps", "steps — a broadcast of step k is used from step k + delay (§9.1); multi-process needs ≥ 1; at most 10000 and the run's steps"),
    ("comm_drop_prob", "probability that a broadcast value is lost at its sender, seeded by `seed` (fault experiments)"),
    ("failsafe", "hold | neutral — plant inputs of a UAV whose agent died: last controls held, or neutral surfaces with drag-balancing thrust"),
    ("topology", "communication graph (§3)"),
    ("topology.kind", "star | line | ring | complete | random | edges | matrix; star = the paper's graph for N = 3"),
    ("topology.extra_degree", "random: expected extra edges per UAV on top of a random spanning tree"),
    ("airframe", "Table 1 (§2.6); SI units, coefficients per rad"),
    ("airframe.mass_kg", "kg — m"),
    ("airframe.span_m", "m — b"),
    ("airframe.wing_area_m2", "m² — S"),
    ("airframe.chord_m", "m — c̄"),
    ("airframe.rho_kgpm3", "kg/m³ — ρ"),
    ("airframe.gravity_mps2", "m/s² — g"),
    ("airframe.j_xx", "kg·m² — CHOSEN, not in Table 1 (D1)"),
    ("airframe.j_yy", "kg·m² — CHOSEN, not in Table 1 (D1)"),
    ("airframe.j_zz", "kg·m² — CHOSEN, not in Table 1 (D1)"),
    ("airframe.j_xz", "kg·m² — enters J as −J_xz (D2)"),
    ("airframe.c_l0", "C_L0"),
    ("airframe.c_l_alpha", "1/rad — C_Lα"),
    ("airframe.c_d0", "C_D0"),
    ("airframe.c_y_beta", "1/rad — C_Yβ"),
    ("airframe.c_roll0", "C_l0"),
    ("airframe.c_roll_beta", "1/rad — C_lβ"),
    ("airframe.c_roll_p", "C_lp (per b·p/2V)"),
    ("airframe.c_roll_r", "C_lr (per b·r/2V)"),
    ("airframe.c_roll_da", "1/rad — C_lδa"),
    ("airframe.c_roll_dr", "1/rad — C_lδr"),
    ("airframe.c_m0", "C_m0"),
    ("airframe.c_m_alpha", "1/rad — C_mα"),
    ("airframe.c_m_q", "C_mq (per c̄·q/2V)"),
    ("airframe.c_m_de", "1/rad — C_mδe"),
    ("airframe.c_n0", "C_n0"),
    ("airframe.c_n_beta", "1/rad — C_nβ"),
    ("airframe.c_n_p", "C_np (per b·p/2V)"),
    ("airframe.c_n_r", "C_nr (per b·r/2V)"),
    ("airframe.c_n_da", "1/rad — C_nδa"),
    ("airframe.c_n_dr", "1/rad — C_nδr"),
    ("controller", "distributed controller (§4–§9)"),
    ("controller.consensus_own", "current | sampled — own value in the consensus terms; sampled is the paper's literal form and diverges under DSTCM (§6.5c, D6)"),
    ("controller.singular", "omit | reg — the singular υ⁻¹ term of (P38) (§6.5a, D5)"),
    ("controller.velocity", "velocity-layer envelope and transform, m/s (§4–§5, §5.5)"),
    ("controller.attitude", "attitude-layer envelope and transform, degrees (§4–§5, §5.5)"),
    ("*.eta0", "m/s or deg — η₀ (P15), must exceed eta_inf"),
    ("*.eta_inf", "m/s or deg — η∞ > 0 (P15)"),
    ("*.t_f", "s — prescribed time T_f > 0 (P15)"),
    ("*.t_s", "s — initial-value shift duration t_s > 0 (P19)"),
    ("*.p1", "p₁ ∈ (0,1) — upper envelope shape (P16)"),
    ("*.p2", "p₂ ∈ (0,1) — lower envelope shape (P16)"),
    ("*.q1", "m/s or deg — maximum opening of U (P17)"),
    ("*.q2", "m/s or deg — maximum opening of L (P17)"),
    ("*.c_relax", "1/s — c_j1, relaxation of B_j (P18)"),
    ("*.c_open", "c_j2, opening gain of B_j (P18)"),
    ("*.delta", "m/s or deg — Δ, gap that opens a boundary; CHOSEN (D9)"),
    ("*.s_exp", "exponent n of S(t); CHOSEN 1 (D3)"),
    ("controller.gains", "§7.6"),
    ("controller.gains.lambda_v", "λ_V — velocity consensus coupling"),
    ("controller.gains.k_v", "k_V — velocity feedback"),
    ("controller.gains.l_v1", "l_V1 — robust/adaptive width"),
    ("controller.gains.l_v2", "l_V2 — robust width"),
    ("controller.gains.o_v", "1/s — o_V, adaptive leak (P39)"),
    ("controller.gains.lambda_omega", "λ_ω — rate consensus coupling"),
    ("controller.gains.k1", "1/s — K₁ attitude feedback; CHOSEN (D8)"),
    ("controller.gains.k2", "1/s — K₂ rate feedback"),
    ("controller.gains.l_omega1", "l_ω1"),
    ("controller.gains.l_omega2", "l_ω2"),
    ("controller.gains.o_omega", "1/s — o_ω, adaptive leak (P72)"),
    ("controller.fuzzy", "IT2 fuzzy basis, 2 inputs × 3 Gaussian sets; CHOSEN (§8, D10)"),
    ("controller.fuzzy.centres", "centres of the three sets"),
    ("controller.fuzzy.sigma_lower", "width of the lower membership function"),
    ("controller.fuzzy.sigma_upper", "width of the upper membership function"),
    ("controller.trigger.sigma1", "σ₁ — weight of ξ² in the event rule (paper 0.001: SETCM/DETCM fire only at t = 0, §9.4)"),
    ("controller.trigger.sigma2", "σ₂ of Θ(x̂) = σ₂(σ₃ + σ₄|x̂|)"),
    ("controller.trigger.sigma3", "σ₃"),
    ("controller.trigger.sigma4", "σ₄"),
    ("controller.trigger.varpi", "1/s — ϖ, decay of ζ"),
    ("controller.trigger.zeta0", "ζ(0); CHOSEN (D11)"),
    ("controller.trigger.m1_velocity", "1/s — M_1V of the DSTCM bound; TUNED (§9.6, D12)"),
    ("controller.trigger.m1_omega", "deg/s² — M_1ω of the DSTCM bound; TUNED (§9.6, D12)"),
    ("controller.trigger.c_omega_d", "1/s — weight of |ω_d|; TUNED (§9.6, D12)"),
    ("commands", "global command (§10); kind = paper | constant (v_ref_mps, att_ref_deg) | script (v_mps, roll_deg, pitch_deg, yaw_deg)"),
    ("commands.kind", "paper: V_r 45→50→55 m/s, φ_r [4,5,5]° with decays at 6 s and 15 s"),
    ("commands.v_mps", "script: [t_s, m/s] points, piecewise linear (§15.2)"),
    ("commands.roll_deg", "script: [t_s, deg] points"),
    ("commands.pitch_deg", "script: [t_s, deg] points"),
    ("commands.yaw_deg", "script: [t_s, deg] points"),
    ("command_estimator", "present: only the leaders know the commands, the others estimate them from broadcasts (§15.1)"),
    ("command_estimator.leaders", "1-based ids of the UAVs that know the commands"),
    ("command_estimator.gain_per_s", "1/s — γ, gain of the estimate's consensus"),
    ("disturbances", "sinusoidal disturbances d(t) = scale·amplitude·cos(freq·t) on one UAV (§2.7, §10)"),
    ("disturbances[].uav", "1-based UAV id"),
    ("disturbances[].layer", "omega (rad/s², d_ω) | velocity (m/s², d_v)"),
    ("disturbances[].start_s", "s — active from"),
    ("disturbances[].end_s", "s — active until (inclusive)"),
    ("disturbances[].amplitude", "rad/s² or m/s² per body axis"),
    ("disturbances[].freq_radps", "rad/s per body axis"),
    ("disturbances[].scale", "multiplies the amplitude (1 = the paper's)"),
    ("metrics", "§11"),
    ("metrics.window_s", "s — window of the Table-3 counts (triggers/monitoring over [0, window))"),
    ("metrics.settle_band", "T_s band, relative to |e(0)| (§11.1)"),
    ("recording", "what the run writes of its trajectory; metrics and trajectory_sha256 always cover every UAV and step"),
    ("recording.trajectory", "auto (CSV up to 20 000 rows, Parquet beyond) | csv | parquet | none"),
    ("recording.uavs", "1-based UAV ids whose rows are written, ascending; omitted ⇒ all"),
    ("recording.every", "write the rows of every k-th step (1 = all)"),
    ("recording.mcap", "run.mcap for Foxglove/Rerun: auto (up to 200 000 recorded rows) | on | off"),
];

/// `a | b | …` of the registered mechanisms.
fn mechanism_doc(reg: &Registry) -> String {
    let names: Vec<&str> = reg.names().collect();
    format!("{} (§9); tables of their own in [mechanisms.<name>]", names.join(" | "))
}

fn doc(path: &str, reg: &Registry) -> Option<String> {
    if path == "mechanism" {
        return Some(mechanism_doc(reg));
    }
    if path == "controller.trigger" {
        let shared: Vec<&str> = reg
            .entries()
            .iter()
            .filter(|e| e.table() == ParamTable::Shared)
            .map(|e| e.name())
            .collect();
        return Some(format!(
            "parameters of {} (§9), and of the derivative bound M_k any rule may ask for",
            shared.join(", ")
        ));
    }
    let leaf = path.rsplit('.').next().unwrap_or(path);
    DOCS.iter()
        .find(|(k, _)| *k == path)
        .or_else(|| {
            DOCS.iter().find(|(k, _)| {
                k.strip_prefix("*.") == Some(leaf)
                    && (path.starts_with("controller.velocity") || path.starts_with("controller.attitude"))
            })
        })
        .map(|(_, d)| d.to_string())
}

/// The default scenario as TOML with a comment on every key (unit and model.md §), the
/// mechanisms of [`Registry::builtin`]. Parsing the text back gives the default scenario.
pub fn commented_toml() -> String {
    commented_toml_with(Registry::builtin())
}

/// [`commented_toml`] listing the mechanisms of `reg`, with the default table of each that has
/// a table of its own, commented out.
pub fn commented_toml_with(reg: &Registry) -> String {
    let value = toml::Value::try_from(Scenario::default()).unwrap_or(toml::Value::Table(Default::default()));
    let mut out = String::from(
        "# dstc-swarm scenario — the paper scenario of docs/model.md §10 with every parameter.\n\
         # Any subset of these keys overrides the default; unknown keys are rejected.\n\
         # § numbers refer to docs/model.md in the dstc-swarm repository; (Pn) to the paper's equations.\n\n",
    );
    if let toml::Value::Table(t) = value {
        emit(&mut out, "", &t, reg);
    }
    own_tables(&mut out, reg);
    out.push_str(
        "\n# Initial conditions (§10). Omitted ⇒ the paper's for agents = 3, seeded and generated otherwise\n",
    );
    out.push_str("# (speed uniform in [38, 42] m/s, Euler angles uniform in [0, 1]°, V formation 20 m apart).\n");
    out.push_str("# Given ⇒ exactly one entry per UAV. speed_mps: m/s along body x (α = β = 0); euler_deg: [φ, θ, ψ] deg;\n# pos_ned_m: NED m. The paper's:\n");
    for ic in InitialCondition::paper() {
        let _ = write!(
            out,
            "# [[initial]]\n# speed_mps = {:?}\n# euler_deg = {:?}\n# pos_ned_m = {:?}\n",
            ic.speed_mps, ic.euler_deg, ic.pos_ned_m
        );
    }
    out
}

/// Each mechanism's own table with its defaults, commented out (the default scenario has none).
fn own_tables(out: &mut String, reg: &Registry) {
    for e in reg.entries().iter().filter(|e| e.table() == ParamTable::Own) {
        let Ok(t) = e.defaults() else { continue };
        if t.is_empty() {
            continue;
        }
        let m = e.meta();
        let _ = writeln!(
            out,
            "\n# {} — {}; used with mechanism = \"{}\"",
            m.display,
            m.summary,
            e.name()
        );
        let _ = writeln!(out, "# [{}]", e.table_path());
        for (k, v) in &t {
            let _ = match m.params.iter().find(|(key, _)| key == k) {
                Some((_, d)) => writeln!(out, "# {k} = {v}  # {d}"),
                None => writeln!(out, "# {k} = {v}"),
            };
        }
    }
}

fn emit(out: &mut String, prefix: &str, t: &toml::Table, reg: &Registry) {
    let path_of = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    for (k, v) in t {
        if is_table_like(v) {
            continue;
        }
        let p = path_of(k);
        match doc(&p, reg) {
            Some(d) => {
                let _ = writeln!(out, "{k} = {v}  # {d}");
            }
            None => {
                let _ = writeln!(out, "{k} = {v}");
            }
        }
    }
    for (k, v) in t {
        let p = path_of(k);
        match v {
            toml::Value::Table(sub) => {
                out.push('\n');
                if let Some(d) = doc(&p, reg) {
                    let _ = writeln!(out, "# {d}");
                }
                let _ = writeln!(out, "[{p}]");
                emit(out, &p, sub, reg);
            }
            toml::Value::Array(items) if is_table_like(v) => {
                out.push('\n');
                if let Some(d) = doc(&p, reg) {
                    let _ = writeln!(out, "# {d}");
                }
                for item in items {
                    if let toml::Value::Table(sub) = item {
                        let _ = writeln!(out, "[[{p}]]");
                        emit(out, &format!("{p}[]"), sub, reg);
                    }
                }
            }
            _ => {}
        }
    }
}

fn is_table_like(v: &toml::Value) -> bool {
    match v {
        toml::Value::Table(_) => true,
        toml::Value::Array(a) => !a.is_empty() && a.iter().all(|x| matches!(x, toml::Value::Table(_))),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printed_default_parses_back_and_every_key_is_documented() {
        let text = commented_toml();
        let back = Scenario::from_toml(&text, "printed").unwrap();
        assert_eq!(back, Scenario::default());
        for line in text.lines() {
            if line.starts_with('#') || line.starts_with('[') || line.trim().is_empty() {
                continue;
            }
            assert!(line.contains("  # "), "undocumented key: {line}");
        }
    }
}

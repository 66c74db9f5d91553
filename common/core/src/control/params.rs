//! The parameters of one agent's controller (model.md §5.5, §7.6, §8, §9).

use serde::{Deserialize, Serialize};

use crate::fuzzy::It2Basis;
use crate::perf::ChannelParams;
use crate::trigger::TriggerParams;

/// Controller gains of §7.6.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gains {
    /// `λ_V`: velocity consensus coupling.
    pub lambda_v: f64,
    /// `k_V`: velocity feedback.
    pub k_v: f64,
    /// `l_{V1}, l_{V2}`: robust-term widths.
    pub l_v1: f64,
    pub l_v2: f64,
    /// `o_V`: leak of the velocity adaptive law (1/s).
    pub o_v: f64,
    /// `λ_ω`: rate consensus coupling (same on all three axes).
    pub lambda_omega: f64,
    /// `K₁`: attitude feedback — chosen, D8.
    pub k1: f64,
    /// `K₂`: rate feedback.
    pub k2: f64,
    pub l_omega1: f64,
    pub l_omega2: f64,
    /// `o_ω`: leak of the rate adaptive law (1/s).
    pub o_omega: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            lambda_v: 10.0,
            k_v: 20.0,
            l_v1: 1.0,
            l_v2: 1.0,
            o_v: 5.0,
            lambda_omega: 20.0,
            k1: 10.0,
            k2: 20.0,
            l_omega1: 1.0,
            l_omega2: 1.0,
            o_omega: 1.0,
        }
    }
}

/// Which own value enters the consensus terms (§6.5c, D6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ConsensusOwn {
    /// The agent's own current value (default; stable).
    Current,
    /// The agent's own last broadcast value (the paper's literal form; diverges under DSTCM).
    Sampled,
}

/// The singular `υ⁻¹` term of (P38) (§6.5a, D5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SingularTerm {
    /// Omitted (default).
    Omit,
    /// Regularised `c_s υ/((υ² + ε_s²)F)`, `c_s = 0.5`, `ε_s = 0.2`.
    Reg,
}

/// Everything one agent's controller needs besides its neighbours (model.md §5.5, §7.6, §8, §9).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    pub velocity: ChannelParams,
    pub attitude: ChannelParams,
    pub gains: Gains,
    pub fuzzy: It2Basis,
    pub trigger: TriggerParams,
    pub consensus_own: ConsensusOwn,
    pub singular: SingularTerm,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            velocity: ChannelParams::paper_velocity(),
            attitude: ChannelParams::paper_attitude(),
            gains: Gains::default(),
            fuzzy: It2Basis::default(),
            trigger: TriggerParams::default(),
            consensus_own: ConsensusOwn::Current,
            singular: SingularTerm::Omit,
        }
    }
}

//! The communication mechanisms of model.md §9 (P25–P30, P52) behind one trait, one instance per
//! triggered signal (`υ_V`, `e_ωp`, `e_ωq`, `e_ωr` of each UAV).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

use crate::math;

/// Parameters shared by every triggered signal (model.md §9.1, §9.6).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TriggerParams {
    /// `σ₁`: weight of `ξ²` in the event rule.
    pub sigma1: f64,
    /// `σ₂, σ₃, σ₄` of the threshold `Θ(x̂) = σ₂(σ₃ + σ₄|x̂|)`.
    pub sigma2: f64,
    pub sigma3: f64,
    pub sigma4: f64,
    /// `ϖ`: decay rate of the dynamic variable `ζ` (1/s).
    pub varpi: f64,
    /// `ζ(0)` — chosen, D11.
    pub zeta0: f64,
    /// `M_{1V}`: constant part of the velocity derivative bound (1/s) — tuned, D12.
    pub m1_velocity: f64,
    /// `M_{1ω}`: constant part of the rate-error derivative bound (deg/s²) — tuned, D12.
    pub m1_omega: f64,
    /// `c_{ωd}`: weight of `|ω_d|` in the rate-error bound (1/s) — tuned, D12.
    pub c_omega_d: f64,
}

impl Default for TriggerParams {
    fn default() -> Self {
        Self {
            sigma1: 0.001,
            sigma2: 1.0,
            sigma3: 1.0,
            sigma4: 1.0,
            varpi: 1.0,
            zeta0: 1.0,
            m1_velocity: 74.0,
            m1_omega: 75.0,
            c_omega_d: 30.0,
        }
    }
}

impl TriggerParams {
    /// Threshold `Θ(x̂) = σ₂(σ₃ + σ₄|x̂|)`.
    #[inline]
    pub fn theta(&self, held: f64) -> f64 {
        self.sigma2 * (self.sigma3 + self.sigma4 * held.abs())
    }
}

/// Which mechanism decides the broadcast instants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MechanismKind {
    /// Dynamic self-triggered (§9.5): the paper's DSTCM.
    Dstcm,
    /// Dynamic event-triggered (§9.4).
    Detcm,
    /// Static event-triggered (§9.3).
    Setcm,
    /// Time-triggered at every step (§9.2).
    Periodic,
    /// Never broadcasts; the consensus terms are zero (control experiment).
    None,
}

impl MechanismKind {
    pub const ALL: [MechanismKind; 5] = [Self::Dstcm, Self::Detcm, Self::Setcm, Self::Periodic, Self::None];

    pub fn name(self) -> &'static str {
        match self {
            Self::Dstcm => "dstcm",
            Self::Detcm => "detcm",
            Self::Setcm => "setcm",
            Self::Periodic => "periodic",
            Self::None => "none",
        }
    }
}

impl fmt::Display for MechanismKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for MechanismKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown mechanism '{s}' (expected one of dstcm, detcm, setcm, periodic, none)"))
    }
}

/// What one evaluation of a trigger did at a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TriggerOutcome {
    /// The rule was evaluated at this step ("monitoring", §11.2).
    pub monitored: bool,
    /// The signal was sampled and broadcast.
    pub fired: bool,
}

/// A communication mechanism for one scalar signal `x` with held value `x̂` (model.md §9).
pub trait TriggerMechanism {
    /// Evaluates the mechanism at step `k` for the current value `x`. `bound` yields the
    /// derivative bound `M_k` (§9.6); only self-triggered rules call it, and only at their
    /// trigger instants. On a fire the held value becomes `x`.
    fn evaluate(&mut self, k: u64, x: f64, bound: &dyn Fn() -> f64) -> TriggerOutcome;
    /// The value last broadcast, `x̂` (0 before the first broadcast).
    fn held(&self) -> f64;
}

/// One signal's trigger, any mechanism; plain data, no heap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trigger {
    kind: MechanismKind,
    p: TriggerParams,
    dt: f64,
    held: f64,
    /// DETCM: `ζ`; DSTCM: the lower bound `ζ̲_k` of (P52).
    zeta: f64,
    /// No evaluation yet: the first one always fires (every mechanism fires at its origin).
    first: bool,
    /// DSTCM: step of the last trigger and of the next one.
    last_k: u64,
    next_k: u64,
}

impl Trigger {
    pub fn new(kind: MechanismKind, p: TriggerParams, dt: f64) -> Self {
        Self {
            kind,
            p,
            dt,
            held: 0.0,
            zeta: p.zeta0,
            first: true,
            last_k: 0,
            next_k: 0,
        }
    }

    pub fn kind(&self) -> MechanismKind {
        self.kind
    }

    /// DSTCM: the step of the next scheduled evaluation.
    pub fn next_step(&self) -> u64 {
        self.next_k
    }
}

impl TriggerMechanism for Trigger {
    #[inline]
    fn evaluate(&mut self, k: u64, x: f64, bound: &dyn Fn() -> f64) -> TriggerOutcome {
        let p = self.p;
        match self.kind {
            MechanismKind::None => TriggerOutcome::default(),
            MechanismKind::Periodic => {
                self.held = x;
                self.first = false;
                TriggerOutcome {
                    monitored: true,
                    fired: true,
                }
            }
            MechanismKind::Setcm => {
                let xi = self.held - x;
                let fired = self.first || p.sigma1 * xi * xi >= p.theta(self.held);
                if fired {
                    self.held = x;
                }
                self.first = false;
                TriggerOutcome { monitored: true, fired }
            }
            MechanismKind::Detcm => {
                let xi = self.held - x;
                let fired = self.first || p.sigma1 * xi * xi >= self.zeta + p.theta(self.held);
                if fired {
                    self.held = x;
                }
                self.first = false;
                let xi = self.held - x;
                self.zeta += self.dt * (-p.varpi * self.zeta - p.sigma1 * xi * xi + p.theta(self.held));
                TriggerOutcome { monitored: true, fired }
            }
            MechanismKind::Dstcm => {
                if !self.first && k < self.next_k {
                    return TriggerOutcome::default();
                }
                self.held = x;
                if !self.first {
                    let elapsed = (k - self.last_k) as f64 * self.dt;
                    self.zeta *= math::exp(-(p.varpi + 1.0) * elapsed);
                }
                self.first = false;
                let m = bound();
                let t_k = (p.sigma2 / p.sigma1 * (p.sigma3 + p.sigma4 * x.abs()) + self.zeta / p.sigma1).sqrt() / m;
                let n = if t_k.is_finite() && t_k > 0.0 {
                    ((t_k / self.dt).floor() as u64).max(1)
                } else {
                    1
                };
                self.last_k = k;
                self.next_k = k + n;
                TriggerOutcome {
                    monitored: true,
                    fired: true,
                }
            }
        }
    }

    fn held(&self) -> f64 {
        self.held
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a trigger on the signal `xs` with the bound `M = m + m_slope·|x|` (the shape of §9.6).
    fn run_with(kind: MechanismKind, xs: impl Fn(u64) -> f64, m: f64, m_slope: f64, steps: u64) -> (Vec<u64>, u64) {
        let mut t = Trigger::new(kind, TriggerParams::default(), 0.005);
        let mut fires = vec![];
        let mut monitored = 0;
        for k in 0..steps {
            let x = xs(k);
            let o = t.evaluate(k, x, &|| m + m_slope * x.abs());
            monitored += o.monitored as u64;
            if o.fired {
                fires.push(k);
            }
        }
        (fires, monitored)
    }

    fn run(kind: MechanismKind, xs: impl Fn(u64) -> f64, m: f64, steps: u64) -> (Vec<u64>, u64) {
        run_with(kind, xs, m, 0.0, steps)
    }

    #[test]
    fn dstcm_intervals_at_least_dt_and_shorter_for_large_values() {
        let (small, mon) = run_with(MechanismKind::Dstcm, |_| 0.01, 74.0, 50.0, 5000);
        assert_eq!(small.len() as u64, mon, "monitoring = triggers");
        assert!(small.windows(2).all(|w| w[1] > w[0]));
        let (large, _) = run_with(MechanismKind::Dstcm, |_| 20.0, 74.0, 50.0, 5000);
        assert!(large.len() > small.len(), "{} vs {}", large.len(), small.len());
        // Steady state with x̂ = 0.01: T → √1010 / 74.5 ≈ 0.4266 s → 85 steps.
        let gap = small[small.len() - 1] - small[small.len() - 2];
        assert_eq!(gap, 85);
        let (flat, _) = run(MechanismKind::Dstcm, |_| 0.0, 74.0, 5000);
        assert_eq!(flat[flat.len() - 1] - flat[flat.len() - 2], 85, "√1000 / 74 = 0.4273 s");
        // A huge bound still gives one step, never zero (no Zeno).
        let (every, _) = run(MechanismKind::Dstcm, |_| 0.0, 1e12, 10);
        assert_eq!(every, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn event_triggered_with_paper_sigma_fire_only_at_start() {
        for kind in [MechanismKind::Setcm, MechanismKind::Detcm] {
            let (fires, mon) = run(kind, |k| (k as f64 * 0.01).sin() * 5.0, 0.0, 5000);
            assert_eq!(fires, vec![0], "{kind}");
            assert_eq!(mon, 5000);
        }
    }

    #[test]
    fn setcm_fires_on_large_jumps() {
        let (fires, _) = run(MechanismKind::Setcm, |k| if k >= 10 { 100.0 } else { 0.0 }, 0.0, 20);
        assert_eq!(fires, vec![0, 10]);
    }

    #[test]
    fn periodic_and_none() {
        let (p, pm) = run(MechanismKind::Periodic, |_| 1.0, 0.0, 100);
        assert_eq!((p.len(), pm), (100, 100));
        let (n, nm) = run(MechanismKind::None, |_| 1.0, 0.0, 100);
        assert_eq!((n.len(), nm), (0, 0));
    }

    #[test]
    fn parse_names() {
        for m in MechanismKind::ALL {
            assert_eq!(m.name().parse::<MechanismKind>(), Ok(m));
        }
        assert!("fast".parse::<MechanismKind>().is_err());
    }
}

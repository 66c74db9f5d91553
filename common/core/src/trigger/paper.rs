//! The paper's mechanisms (model.md §9.2–§9.5): periodic, SETCM, DETCM, DSTCM, and `none`.
//! The event and self-triggered rules share one parameter table, `[controller.trigger]`.

use serde::{Deserialize, Serialize};

use super::instance::Rule;
use super::{Context, Meta, NoParams, ParamTable, Toward, Trigger, TriggerMechanism, TriggerOutcome, Weight};
use crate::math;

/// Parameters shared by the event and self-triggered rules (model.md §9.1, §9.6), and the
/// constants of the derivative bound `M_k` the controller computes for every rule.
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

/// A larger σ₁ makes `σ₁ξ²` reach the threshold sooner: more events.
const SIGMA1: Weight = Weight {
    key: "sigma1",
    symbol: "σ₁",
    more_messages: Toward::Larger,
};

/// Dynamic self-triggered (§9.5, P52): the paper's DSTCM. At each trigger instant it
/// broadcasts and schedules the next from the derivative bound `M_k`; in between it does not
/// look at the signal.
#[derive(Clone, Debug, PartialEq)]
pub struct Dstcm {
    p: TriggerParams,
    dt: f64,
    /// The lower bound `ζ̲_k` of (P52).
    zeta: f64,
    /// No evaluation yet: the first one always fires.
    first: bool,
    /// Steps of the last trigger and of the next one.
    last_k: u64,
    next_k: u64,
}

impl Dstcm {
    /// The step of the next scheduled evaluation.
    pub fn next_step(&self) -> u64 {
        self.next_k
    }
}

impl TriggerMechanism for Dstcm {
    const NAME: &'static str = "dstcm";
    const META: Meta = Meta {
        display: "DSTCM",
        summary: "dynamic self-triggered, the paper's (§9.5)",
        colour: [214, 39, 40],
        weight: None,
        consensus: true,
        params: &[],
    };
    const TABLE: ParamTable = ParamTable::Shared;
    type Params = TriggerParams;

    fn new(p: &TriggerParams, _channel: usize, dt: f64) -> Self {
        Self {
            p: *p,
            dt,
            zeta: p.zeta0,
            first: true,
            last_k: 0,
            next_k: 0,
        }
    }

    #[inline]
    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome {
        let (p, k, x) = (self.p, cx.k, cx.x);
        if !self.first && k < self.next_k {
            return TriggerOutcome::default();
        }
        if !self.first {
            let elapsed = (k - self.last_k) as f64 * self.dt;
            self.zeta *= math::exp(-(p.varpi + 1.0) * elapsed);
        }
        self.first = false;
        let m = cx.derivative_bound();
        let t_k = (p.sigma2 / p.sigma1 * (p.sigma3 + p.sigma4 * x.abs()) + self.zeta / p.sigma1).sqrt() / m;
        let n = if t_k.is_finite() && t_k > 0.0 {
            ((t_k / self.dt).floor() as u64).max(1)
        } else {
            1
        };
        self.last_k = k;
        self.next_k = k + n;
        TriggerOutcome::monitored(true)
    }

    fn into_trigger(self) -> Trigger {
        Trigger::of(Rule::Dstcm(self))
    }
}

/// The event-triggered rules (§9.3, §9.4): fire when `σ₁ξ² ≥ ζ + Θ(x̂)`, `ξ = x̂ − x`. With
/// `DYNAMIC` (DETCM) `ζ` is the dynamic variable `ζ̇ = −ϖζ − σ₁ξ² + Θ(x̂)` (Euler, after the
/// decision, from `ζ(0)`); without it (SETCM) there is no `ζ`: the rule is `σ₁ξ² ≥ Θ(x̂)`.
#[derive(Clone, Debug, PartialEq)]
pub struct EventTriggered<const DYNAMIC: bool> {
    p: TriggerParams,
    dt: f64,
    zeta: f64,
    first: bool,
}

/// Dynamic event-triggered (§9.4).
pub type Detcm = EventTriggered<true>;
/// Static event-triggered (§9.3).
pub type Setcm = EventTriggered<false>;

impl<const DYNAMIC: bool> TriggerMechanism for EventTriggered<DYNAMIC> {
    const NAME: &'static str = if DYNAMIC { "detcm" } else { "setcm" };
    const META: Meta = Meta {
        display: if DYNAMIC { "DETCM" } else { "SETCM" },
        summary: if DYNAMIC {
            "dynamic event-triggered (§9.4)"
        } else {
            "static event-triggered (§9.3)"
        },
        colour: if DYNAMIC { [31, 119, 180] } else { [44, 160, 44] },
        weight: Some(SIGMA1),
        consensus: true,
        params: &[],
    };
    const TABLE: ParamTable = ParamTable::Shared;
    type Params = TriggerParams;

    fn new(p: &TriggerParams, _channel: usize, dt: f64) -> Self {
        Self {
            p: *p,
            dt,
            zeta: p.zeta0,
            first: true,
        }
    }

    #[inline]
    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome {
        let (p, x) = (self.p, cx.x);
        let xi = cx.held - x;
        let threshold = if DYNAMIC {
            self.zeta + p.theta(cx.held)
        } else {
            p.theta(cx.held)
        };
        let fired = self.first || p.sigma1 * xi * xi >= threshold;
        self.first = false;
        if DYNAMIC {
            let held = if fired { x } else { cx.held };
            let xi = held - x;
            self.zeta += self.dt * (-p.varpi * self.zeta - p.sigma1 * xi * xi + p.theta(held));
        }
        TriggerOutcome::monitored(fired)
    }

    fn into_trigger(self) -> Trigger {
        let Self { p, dt, zeta, first } = self;
        Trigger::of(if DYNAMIC {
            Rule::Detcm(Detcm { p, dt, zeta, first })
        } else {
            Rule::Setcm(Setcm { p, dt, zeta, first })
        })
    }
}

/// The rules that do not look at the signal: with `EVERY_STEP`, time-triggered at every step
/// (§9.2, `periodic`); without, never broadcasting, the consensus terms zero (`none`, the
/// control experiment).
#[derive(Clone, Debug, PartialEq)]
pub struct Fixed<const EVERY_STEP: bool>;

/// Time-triggered at every step (§9.2).
pub type Periodic = Fixed<true>;
/// Never broadcasts; the consensus terms are zero (control experiment).
pub type Silent = Fixed<false>;

impl<const EVERY_STEP: bool> TriggerMechanism for Fixed<EVERY_STEP> {
    const NAME: &'static str = if EVERY_STEP { "periodic" } else { "none" };
    const META: Meta = Meta {
        display: Self::NAME,
        summary: if EVERY_STEP {
            "time-triggered at every step (§9.2)"
        } else {
            "never broadcasts; the consensus terms are zero (control experiment)"
        },
        colour: if EVERY_STEP { [20, 20, 20] } else { [148, 103, 189] },
        weight: None,
        consensus: EVERY_STEP,
        params: &[],
    };
    type Params = NoParams;

    fn new(_: &NoParams, _channel: usize, _dt: f64) -> Self {
        Self
    }

    #[inline]
    fn evaluate(&mut self, _: &Context<'_>) -> TriggerOutcome {
        if EVERY_STEP {
            TriggerOutcome::monitored(true)
        } else {
            TriggerOutcome::default()
        }
    }

    fn into_trigger(self) -> Trigger {
        Trigger::of(if EVERY_STEP {
            Rule::Periodic(Fixed)
        } else {
            Rule::Silent(Fixed)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Mechanism, ParamSource, Registry};
    use super::*;

    fn mechanism(name: &str) -> Mechanism {
        let p = TriggerParams::default();
        let e = Registry::builtin().get(name).expect("a built-in");
        e.build(ParamSource { trigger: &p, own: None })
            .expect("default parameters")
    }

    /// Runs a trigger on the signal `xs` with the bound `M = m + m_slope·|x|` (the shape of §9.6).
    fn run_with(name: &str, xs: impl Fn(u64) -> f64, m: f64, m_slope: f64, steps: u64) -> (Vec<u64>, u64) {
        let dt = 0.005;
        let mut t = mechanism(name).trigger(0, dt);
        let mut fires = vec![];
        let mut monitored = 0;
        for k in 0..steps {
            let x = xs(k);
            let bound = || m + m_slope * x.abs();
            let o = t.evaluate(Context::new(k, k as f64 * dt, dt, 0, x, &bound));
            monitored += o.monitored as u64;
            if o.fired {
                assert_eq!(t.held(), x, "a fire samples the signal");
                fires.push(k);
            }
        }
        (fires, monitored)
    }

    fn run(name: &str, xs: impl Fn(u64) -> f64, m: f64, steps: u64) -> (Vec<u64>, u64) {
        run_with(name, xs, m, 0.0, steps)
    }

    #[test]
    fn dstcm_intervals_at_least_dt_and_shorter_for_large_values() {
        let (small, mon) = run_with("dstcm", |_| 0.01, 74.0, 50.0, 5000);
        assert_eq!(small.len() as u64, mon, "monitoring = triggers");
        assert!(small.windows(2).all(|w| w[1] > w[0]));
        let (large, _) = run_with("dstcm", |_| 20.0, 74.0, 50.0, 5000);
        assert!(large.len() > small.len(), "{} vs {}", large.len(), small.len());
        // Steady state with x̂ = 0.01: T → √1010 / 74.5 ≈ 0.4266 s → 85 steps.
        let gap = small[small.len() - 1] - small[small.len() - 2];
        assert_eq!(gap, 85);
        let (flat, _) = run("dstcm", |_| 0.0, 74.0, 5000);
        assert_eq!(flat[flat.len() - 1] - flat[flat.len() - 2], 85, "√1000 / 74 = 0.4273 s");
        // A huge bound still gives one step, never zero (no Zeno).
        let (every, _) = run("dstcm", |_| 0.0, 1e12, 10);
        assert_eq!(every, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn event_triggered_with_paper_sigma_fire_only_at_start() {
        for name in ["setcm", "detcm"] {
            let (fires, mon) = run(name, |k| (k as f64 * 0.01).sin() * 5.0, 0.0, 5000);
            assert_eq!(fires, vec![0], "{name}");
            assert_eq!(mon, 5000);
        }
    }

    #[test]
    fn setcm_fires_on_large_jumps() {
        let (fires, _) = run("setcm", |k| if k >= 10 { 100.0 } else { 0.0 }, 0.0, 20);
        assert_eq!(fires, vec![0, 10]);
    }

    #[test]
    fn periodic_and_none() {
        let (p, pm) = run("periodic", |_| 1.0, 0.0, 100);
        assert_eq!((p.len(), pm), (100, 100));
        let (n, nm) = run("none", |_| 1.0, 0.0, 100);
        assert_eq!((n.len(), nm), (0, 0));
    }
}

//! Prescribed-time performance functions, self-adjusting boundaries and the error/state
//! transformation of one scalar channel (model.md §4–§5, P15–P24).

use serde::{Deserialize, Serialize};

use crate::math;
use crate::sgn;

/// Parameters of one channel's performance envelope and transform (model.md §5.5 table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelParams {
    /// `η₀`: envelope size at t = 0 (m/s or deg).
    pub eta0: f64,
    /// `η∞`: envelope size from `T_f` on (m/s or deg).
    pub eta_inf: f64,
    /// `T_f`: prescribed convergence time (s).
    pub t_f: f64,
    /// `t_s`: duration of the initial-value shift `S(t)` (s).
    pub t_s: f64,
    /// `p₁, p₂ ∈ (0,1)`: envelope shape (P16).
    pub p1: f64,
    pub p2: f64,
    /// `q₁, q₂`: maximum opening of the self-adjusting boundaries (P17).
    pub q1: f64,
    pub q2: f64,
    /// `c_{j1}`: relaxation rate of `B_j` (1/s) (P18).
    pub c_relax: f64,
    /// `c_{j2}`: opening gain of `B_j` (P18).
    pub c_open: f64,
    /// `Δ`: gap below which a boundary opens (m/s or deg) — chosen, D9.
    pub delta: f64,
    /// Exponent `n` of `S(t) = ((t_s − t)/t_s)ⁿ` — chosen `1`, D3.
    pub s_exp: f64,
}

impl ChannelParams {
    /// Velocity layer of §5.5 (m/s).
    pub fn paper_velocity() -> Self {
        Self {
            eta0: 10.0,
            eta_inf: 1.0,
            t_f: 7.0,
            t_s: 5.0,
            p1: 0.5,
            p2: 0.5,
            q1: 20.0,
            q2: 20.0,
            c_relax: 3.0,
            c_open: 0.3,
            delta: 0.1,
            s_exp: 1.0,
        }
    }
    /// Attitude layer of §5.5 (degrees).
    pub fn paper_attitude() -> Self {
        Self {
            eta0: 10.0,
            eta_inf: 1.0,
            t_f: 5.0,
            t_s: 3.0,
            p1: 0.5,
            p2: 0.5,
            q1: 12.0,
            q2: 12.0,
            c_relax: 5.0,
            c_open: 0.9,
            delta: 0.1,
            s_exp: 1.0,
        }
    }
}

impl Default for ChannelParams {
    fn default() -> Self {
        Self::paper_velocity()
    }
}

/// Prescribed-time performance function `η(t)` of (P15), model.md §4.1:
/// `η = (η₀ − η∞) e^{−t/(T_f − t)} + η∞` for `t < T_f`, `η∞` after; C¹ at `T_f`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerformanceFunction {
    pub eta0: f64,
    pub eta_inf: f64,
    pub t_f: f64,
}

impl PerformanceFunction {
    /// `(η, η̇)` at time `t ≥ 0` (s since the channel's origin).
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64) {
        let rem = self.t_f - t;
        if rem < 1e-9 || t / rem > 700.0 {
            return (self.eta_inf, 0.0);
        }
        let x = math::exp(-t / rem);
        let a = self.eta0 - self.eta_inf;
        (a * x + self.eta_inf, -a * x * self.t_f / (rem * rem))
    }
}

/// The one-sided envelope `[P₂, P₁]` of (P16), model.md §4.2, on the side of the initial error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerformanceBound {
    pub eta: PerformanceFunction,
    /// `s₀ = sgn(e(0))`.
    pub s0: f64,
    pub p1: f64,
    pub p2: f64,
}

/// `(P₁, P₂, Ṗ₁, Ṗ₂)` at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Envelope {
    pub p1: f64,
    pub p2: f64,
    pub p1_dot: f64,
    pub p2_dot: f64,
}

impl PerformanceBound {
    #[inline]
    pub fn eval(&self, t: f64) -> Envelope {
        let (eta, eta_dot) = self.eta.eval(t);
        let base = self.s0 * (eta - self.eta.eta_inf);
        Envelope {
            p1: base + self.p1 * eta,
            p2: base - self.p2 * eta,
            p1_dot: (self.s0 + self.p1) * eta_dot,
            p2_dot: (self.s0 - self.p2) * eta_dot,
        }
    }
}

/// Self-adjusting boundary state `B_j` of (P17, P18), model.md §4.3:
/// `Q_j = q_j tanh B_j`, `Ḃ_j = −c_{j1}B_j + c_{j2}G_j`, `G_j = (sgn(gap − Δ) − 1)(gap − Δ)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SelfAdjustingBoundary {
    /// `B₁` (upper) and `B₂` (lower), both ≥ 0.
    pub b: [f64; 2],
}

/// Everything one channel's transform yields at one instant (model.md §4–§5).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ChannelOutput {
    /// Raw error `e` (m/s or deg).
    pub e: f64,
    /// Shifted error `E = e − hS(t)` (P19).
    pub big_e: f64,
    /// Boundaries `U = P₁ + Q₁`, `L = P₂ − Q₂`.
    pub upper: f64,
    pub lower: f64,
    /// Nominal envelope `P₁`, `P₂` (boundaries without opening).
    pub p1: f64,
    pub p2: f64,
    /// `Π = (E − L)/D` (P20); in (0,1) when the constraint holds.
    pub pi: f64,
    /// Transformed state `υ = ln(Π/(1−Π))` (P20).
    pub upsilon: f64,
    /// `F = D/((E−L)(U−E))` (P22).
    pub gain_f: f64,
    /// `ς = −L̇/(E−L) − U̇/(U−E)` (P24, exact form, D4).
    pub varsigma: f64,
    /// `h Ṡ(t)`: the shift's rate, which the controllers feed forward.
    pub h_s_dot: f64,
}

impl ChannelOutput {
    /// True when `L < E < U`, i.e. `Π ∈ (0,1)` and everything finite.
    pub fn holds(&self) -> bool {
        self.big_e > self.lower && self.big_e < self.upper && self.upsilon.is_finite() && self.gain_f.is_finite()
    }
    /// Constraint margin `min(Π, 1−Π)`.
    pub fn margin(&self) -> f64 {
        self.pi.min(1.0 - self.pi)
    }
}

/// One channel's error and state transformation (model.md §4–§5), with its internal state (the
/// shift `h` fixed at the channel's origin and the boundary states `B_j`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorTransform {
    params: ChannelParams,
    bound: PerformanceBound,
    /// `h = e(0) − ½(P₁(0) + P₂(0))` (P19).
    h: f64,
    boundary: SelfAdjustingBoundary,
    /// Time origin (s): 0, or the rejoin time of a restarted agent.
    t0: f64,
}

impl ErrorTransform {
    /// Initialises the transform from the channel's first error `e0` at time `t0`, so that
    /// `E(t0)` is the envelope midpoint and `υ(t0) = 0` (§5.1).
    pub fn new(params: ChannelParams, e0: f64, t0: f64) -> Self {
        let bound = PerformanceBound {
            eta: PerformanceFunction {
                eta0: params.eta0,
                eta_inf: params.eta_inf,
                t_f: params.t_f,
            },
            s0: sgn(e0),
            p1: params.p1,
            p2: params.p2,
        };
        let env = bound.eval(0.0);
        Self {
            params,
            bound,
            h: e0 - 0.5 * (env.p1 + env.p2),
            boundary: SelfAdjustingBoundary::default(),
            t0,
        }
    }

    pub fn shift_h(&self) -> f64 {
        self.h
    }

    pub fn boundary(&self) -> &SelfAdjustingBoundary {
        &self.boundary
    }

    /// `(S, Ṡ)` at local time `t` (§5.1).
    #[inline]
    fn shift(&self, t: f64) -> (f64, f64) {
        let ts = self.params.t_s;
        if t >= ts {
            return (0.0, 0.0);
        }
        let r = (ts - t) / ts;
        let n = self.params.s_exp;
        if n == 1.0 {
            (r, -1.0 / ts)
        } else {
            (math::powf(r, n), -n / ts * math::powf(r, n - 1.0))
        }
    }

    /// Evaluates the transform for error `e` at absolute time `t`, then advances `B_j` by one
    /// forward-Euler step of `dt` (G from the current E, U, L — §4.3).
    #[inline]
    pub fn step(&mut self, e: f64, t: f64, dt: f64) -> ChannelOutput {
        let out = self.eval(e, t);
        let p = &self.params;
        let g1 = gap_drive(out.upper - out.big_e, p.delta);
        let g2 = gap_drive(out.big_e - out.lower, p.delta);
        for (b, g) in self.boundary.b.iter_mut().zip([g1, g2]) {
            *b += dt * (-p.c_relax * *b + p.c_open * g);
        }
        out
    }

    /// Evaluates the transform without changing any state.
    #[inline]
    pub fn eval(&self, e: f64, t: f64) -> ChannelOutput {
        let tl = t - self.t0;
        let p = &self.params;
        let env = self.bound.eval(tl);
        let (s, s_dot) = self.shift(tl);
        let big_e = e - self.h * s;
        let [b1, b2] = self.boundary.b;
        let (th1, th2) = (math::tanh(b1), math::tanh(b2));
        let upper = env.p1 + p.q1 * th1;
        let lower = env.p2 - p.q2 * th2;
        // Ḃ_j with G_j from the current (E, U, L); the same values `step` then integrates.
        let b1_dot = -p.c_relax * b1 + p.c_open * gap_drive(upper - big_e, p.delta);
        let b2_dot = -p.c_relax * b2 + p.c_open * gap_drive(big_e - lower, p.delta);
        let upper_dot = env.p1_dot + p.q1 * (1.0 - th1 * th1) * b1_dot;
        let lower_dot = env.p2_dot - p.q2 * (1.0 - th2 * th2) * b2_dot;
        let d = upper - lower;
        let el = big_e - lower;
        let ue = upper - big_e;
        let pi = el / d;
        ChannelOutput {
            e,
            big_e,
            upper,
            lower,
            p1: env.p1,
            p2: env.p2,
            pi,
            // ln(Π/(1−Π)) = ln(el/ue): one `ln` (el/ue is exact to rounding; el, ue > 0 when it holds).
            upsilon: math::ln(el / ue),
            gain_f: d / (el * ue),
            varsigma: -lower_dot / el - upper_dot / ue,
            h_s_dot: self.h * s_dot,
        }
    }
}

/// `G = (sgn(gap − Δ) − 1)(gap − Δ)`: zero while `gap > Δ`, `2(Δ − gap)` below (§4.3).
#[inline]
fn gap_drive(gap: f64, delta: f64) -> f64 {
    let x = gap - delta;
    (sgn(x) - 1.0) * x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eta_hits_its_ends_and_decreases() {
        let f = PerformanceFunction {
            eta0: 10.0,
            eta_inf: 1.0,
            t_f: 5.0,
        };
        assert_eq!(f.eval(0.0).0, 10.0);
        assert_eq!(f.eval(5.0), (1.0, 0.0));
        assert_eq!(f.eval(9.0), (1.0, 0.0));
        let mut prev = f64::INFINITY;
        for k in 0..=1000 {
            let (eta, eta_dot) = f.eval(k as f64 * 0.005);
            assert!(eta <= prev && eta_dot <= 0.0);
            prev = eta;
        }
        // η̇ matches a central difference.
        let (t, h) = (2.0, 1e-6);
        let num = (f.eval(t + h).0 - f.eval(t - h).0) / (2.0 * h);
        assert!((num - f.eval(t).1).abs() < 1e-6);
    }

    #[test]
    fn p2_below_p1_everywhere() {
        for s0 in [-1.0, 0.0, 1.0] {
            let b = PerformanceBound {
                eta: PerformanceFunction {
                    eta0: 10.0,
                    eta_inf: 1.0,
                    t_f: 7.0,
                },
                s0,
                p1: 0.5,
                p2: 0.5,
            };
            for k in 0..2000 {
                let env = b.eval(k as f64 * 0.005);
                assert!(env.p2 < env.p1);
            }
            let end = b.eval(7.0);
            assert_eq!((end.p1, end.p2), (0.5, -0.5));
        }
    }

    #[test]
    fn transform_starts_at_envelope_midpoint() {
        // UAV 2 velocity of the paper: e(0) = −3 m/s → h = 6, envelope [−14, −4] (§10).
        let mut tr = ErrorTransform::new(ChannelParams::paper_velocity(), -3.0, 0.0);
        assert_eq!(tr.shift_h(), 6.0);
        let out = tr.step(-3.0, 0.0, 0.005);
        assert_eq!((out.lower, out.upper), (-14.0, -4.0));
        assert_eq!(out.big_e, -9.0);
        assert_eq!(out.pi, 0.5);
        assert_eq!(out.upsilon, 0.0);
        assert!(out.holds());
    }

    #[test]
    fn pi_in_unit_interval_inside_and_derivative_exact() {
        let mut tr = ErrorTransform::new(ChannelParams::paper_attitude(), -4.0, 0.0);
        let dt = 1e-6;
        for &e in &[-4.0, -3.0, -1.0, -0.2] {
            let a = tr.eval(e, 1.0);
            assert!(a.pi > 0.0 && a.pi < 1.0 && a.holds());
            // υ̇ = F Ė + ς with Ė = −h Ṡ at constant e (the exact form, D4).
            let b = tr.eval(e, 1.0 + dt);
            let num = (b.upsilon - a.upsilon) / dt;
            let ana = a.gain_f * (-a.h_s_dot) + a.varsigma;
            assert!((num - ana).abs() < 1e-4 * (1.0 + ana.abs()), "{num} vs {ana}");
        }
        let _ = tr.step(-4.0, 0.0, 0.005);
    }

    #[test]
    fn boundary_opens_below_delta_and_relaxes_after() {
        let p = ChannelParams::paper_attitude();
        let mut tr = ErrorTransform::new(p, -4.0, 0.0);
        // After T_f the envelope is [−0.5, 0.5]; push E to within Δ/2 of U.
        let t = 10.0;
        let nominal = tr.eval(0.0, t);
        assert_eq!(nominal.upper, 0.5);
        for k in 0..200 {
            tr.step(0.46, t + k as f64 * 0.005, 0.005);
        }
        let opened = tr.eval(0.46, t + 1.0);
        assert!(
            tr.boundary().b[0] > 0.0 && opened.upper > 0.5,
            "upper opened to {}",
            opened.upper
        );
        assert_eq!(tr.boundary().b[1], 0.0, "the lower boundary did not move");
        for k in 0..2000 {
            tr.step(0.0, t + 1.0 + k as f64 * 0.005, 0.005);
        }
        let relaxed = tr.eval(0.0, t + 11.0);
        assert!(relaxed.upper - 0.5 < 1e-6 && relaxed.upper < opened.upper);
    }
}

//! Interval type-2 fuzzy basis (model.md §8, P13–P14): 2 inputs × 3 Gaussian sets = 9 rules with
//! uncertain widths; type reduction by the average of the lower and upper normalised firings.

use serde::{Deserialize, Serialize};

use crate::math;

/// Shape of the IT2 fuzzy logic system (chosen, D10).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct It2Basis {
    /// Centres of the three Gaussian sets of each input.
    pub centres: [f64; 3],
    /// Width of the lower membership function `σ̲`.
    pub sigma_lower: f64,
    /// Width of the upper membership function `σ̄ > σ̲`.
    pub sigma_upper: f64,
}

impl Default for It2Basis {
    fn default() -> Self {
        Self {
            centres: [-1.0, 0.0, 1.0],
            sigma_lower: 0.6,
            sigma_upper: 1.0,
        }
    }
}

impl It2Basis {
    /// The basis prepared for evaluation (its constants computed once; see [`It2System`]).
    pub fn system(&self) -> It2System {
        let ku = -0.5 / (self.sigma_upper * self.sigma_upper);
        let kl = -0.5 / (self.sigma_lower * self.sigma_lower);
        let [c0, c1, c2] = self.centres;
        let h = c1 - c0;
        let spacing = (h > 0.0 && c2 - c1 == h).then(|| {
            let side = |k: f64| {
                let c = math::exp(k * h * h);
                EvenSide {
                    slope: 2.0 * k * h,
                    c,
                    inv_c: 1.0 / c,
                }
            };
            Even {
                mid: c1,
                lower: side(kl),
                upper: side(ku),
            }
        });
        It2System {
            centres: self.centres,
            kl,
            ku,
            even: spacing,
        }
    }

    /// The basis vector `S = ½(s_l + s_r) ∈ ℝ⁹` for inputs `(x1, x2)` (see [`It2System::basis`]).
    pub fn basis(&self, x1: f64, x2: f64) -> [f64; 9] {
        self.system().basis(x1, x2)
    }

    /// `SᵀS ∈ [1/9, 1]` (see [`It2System::norm_sq`]).
    pub fn norm_sq(&self, x1: f64, x2: f64) -> f64 {
        self.system().norm_sq(x1, x2)
    }
}

/// Normalised (lower, upper) memberships of one input's three sets.
pub type Memberships = ([f64; 3], [f64; 3]);

/// An [`It2Basis`] ready to evaluate: the Gaussian exponents `k = −1/(2σ²)` and, for evenly
/// spaced centres (the default −1, 0, 1), the constants that need one `exp` per input and
/// width instead of three.
///
/// Only *normalised* memberships `μ_i / Σ_j μ_j` enter the basis (§8), so a common factor of
/// the three cancels: relative to the middle set, `μ_{0,2}/μ_1 = C·e^{±2kh(x−c₁)}` with
/// `C = e^{kh²}`, so one `y = e^{−2|k|h|x−c₁|}` gives all three: scaled by `y/C`, the far,
/// middle and near sets are `(y², y/C, 1)`. As `y ≤ 1` nothing overflows, the sum is at least
/// 1, and far out (`y` → 0) the basis is exactly the nearest set's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct It2System {
    centres: [f64; 3],
    kl: f64,
    ku: f64,
    even: Option<Even>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Even {
    mid: f64,
    lower: EvenSide,
    upper: EvenSide,
}

/// One width of evenly spaced sets: `2kh`, `C = e^{kh²}` and `1/C`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct EvenSide {
    slope: f64,
    c: f64,
    inv_c: f64,
}

impl EvenSide {
    /// Normalised memberships of the three sets at offset `d = x − c₁` from the middle one.
    #[inline]
    fn normalised(&self, d: f64) -> [f64; 3] {
        // slope < 0: y ≤ 1. Relative to the middle set the far one is C·y and the near one
        // C/y; times y/C, no branch and one division (the sum is in [1, 2 + 1/C]).
        let y = math::exp(self.slope * d.abs());
        let (far, mid, near) = (y * y, y * self.inv_c, 1.0);
        let inv_sum = 1.0 / (far + mid + near);
        let m = if d >= 0.0 { [far, mid, near] } else { [near, mid, far] };
        m.map(|v| v * inv_sum)
    }
}

impl It2System {
    /// The basis vector `S = ½(s_l + s_r) ∈ ℝ⁹` for inputs `(x1, x2)`; rule `3a + b` pairs set
    /// `a` of input 1 with set `b` of input 2.
    pub fn basis(&self, x1: f64, x2: f64) -> [f64; 9] {
        // Firing strengths are products, so the normalisation factorises per input; normalising
        // each input first keeps far-out inputs from underflowing the products.
        let (lo1, up1) = self.memberships(x1);
        let (lo2, up2) = self.memberships(x2);
        let mut s = [0.0; 9];
        for a in 0..3 {
            for b in 0..3 {
                s[3 * a + b] = 0.5 * (lo1[a] * lo2[b] + up1[a] * up2[b]);
            }
        }
        s
    }

    /// `SᵀS ∈ [1/9, 1]` — the only quantity the controllers use (§8).
    #[inline]
    pub fn norm_sq(&self, x1: f64, x2: f64) -> f64 {
        self.norm_sq_with(&self.memberships(x1), x2)
    }

    /// [`Self::norm_sq`] with the memberships of `x1` given (from [`Self::memberships`]), for
    /// several `x2` against one `x1`; the same bits as `norm_sq(x1, x2)`.
    #[inline]
    pub fn norm_sq_with(&self, m1: &Memberships, x2: f64) -> f64 {
        let (lo1, up1) = m1;
        let (lo2, up2) = self.memberships(x2);
        let mut sum = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                let v = 0.5 * (lo1[a] * lo2[b] + up1[a] * up2[b]);
                sum += v * v;
            }
        }
        sum
    }

    /// Normalised lower and upper memberships of the three sets at `x`.
    #[inline]
    pub fn memberships(&self, x: f64) -> Memberships {
        match &self.even {
            Some(e) => (e.lower.normalised(x - e.mid), e.upper.normalised(x - e.mid)),
            None => (self.general(x, self.kl), self.general(x, self.ku)),
        }
    }

    /// Any centres: `e^{k(x−c_i)² − max_j k(x−c_j)²}`, normalised (three `exp`s).
    fn general(&self, x: f64, k: f64) -> [f64; 3] {
        let q = self.centres.map(|c| k * (x - c) * (x - c));
        let top = q[0].max(q[1]).max(q[2]);
        let m = q.map(|v| math::exp(v - top));
        let sum: f64 = m.iter().sum();
        m.map(|v| v / sum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn basis_is_a_partition_with_bounded_norm(x1 in -50.0f64..50.0, x2 in -50.0f64..50.0) {
            let b = It2Basis::default();
            let s = b.basis(x1, x2);
            let sum: f64 = s.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-12);
            prop_assert!(s.iter().all(|v| *v >= 0.0));
            let n = b.norm_sq(x1, x2);
            prop_assert!((1.0 / 9.0 - 1e-12..=1.0 + 1e-12).contains(&n));
        }
    }

    /// The memberships of §8 as written: three Gaussians per width, normalised.
    fn direct(b: &It2Basis, x1: f64, x2: f64) -> [f64; 9] {
        let m = |x: f64, sigma: f64| {
            let g = b.centres.map(|c| math::exp(-(x - c) * (x - c) / (2.0 * sigma * sigma)));
            let sum: f64 = g.iter().sum();
            g.map(|v| v / sum)
        };
        let (lo1, up1, lo2, up2) = (
            m(x1, b.sigma_lower),
            m(x1, b.sigma_upper),
            m(x2, b.sigma_lower),
            m(x2, b.sigma_upper),
        );
        let mut s = [0.0; 9];
        for a in 0..3 {
            for c in 0..3 {
                s[3 * a + c] = 0.5 * (lo1[a] * lo2[c] + up1[a] * up2[c]);
            }
        }
        s
    }

    proptest! {
        /// Where the direct formula does not underflow, the one-`exp` form equals it.
        #[test]
        fn one_exp_form_is_the_direct_formula(x1 in -8.0f64..8.0, x2 in -8.0f64..8.0) {
            for b in [
                It2Basis::default(),
                It2Basis { centres: [-2.0, 0.5, 3.0], sigma_lower: 0.8, sigma_upper: 1.5 },
                It2Basis { centres: [-2.0, 0.5, 2.0], sigma_lower: 0.8, sigma_upper: 1.5 },
                It2Basis { centres: [0.0, 1.0, 2.0], sigma_lower: 1.0, sigma_upper: 1.0 },
            ] {
                let (got, want) = (b.basis(x1, x2), direct(&b, x1, x2));
                for (g, w) in got.iter().zip(want) {
                    prop_assert!((g - w).abs() <= 1e-12, "{b:?} at ({x1}, {x2}): {got:?} vs {want:?}");
                }
            }
        }
    }

    #[test]
    fn evenly_spaced_centres_take_the_one_exp_path() {
        assert!(It2Basis::default().system().even.is_some());
        let uneven = It2Basis {
            centres: [-2.0, 0.5, 2.0],
            ..It2Basis::default()
        };
        assert!(uneven.system().even.is_none());
    }

    #[test]
    fn extremes_concentrate_on_one_rule() {
        let b = It2Basis::default();
        assert!(b.norm_sq(0.0, 0.0) < 0.3);
        assert!(b.norm_sq(1e3, -1e3) > 0.999);
        // Beyond where every Gaussian underflows, all weight is on the nearest set's rule.
        assert_eq!(b.basis(1e3, -1e3)[6], 1.0);
        assert_eq!(b.basis(-1e300, 1e300)[2], 1.0);
    }
}

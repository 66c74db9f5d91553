//! Interval type-2 fuzzy basis (spec §8, P13–P14): 2 inputs × 3 Gaussian sets = 9 rules with
//! uncertain widths; type reduction by the average of the lower and upper normalised firings.

use serde::{Deserialize, Serialize};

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
    /// The basis vector `S = ½(s_l + s_r) ∈ ℝ⁹` for inputs `(x1, x2)`; rule `3a + b` pairs set
    /// `a` of input 1 with set `b` of input 2.
    pub fn basis(&self, x1: f64, x2: f64) -> [f64; 9] {
        let (lo1, up1) = self.memberships(x1);
        let (lo2, up2) = self.memberships(x2);
        // Firing strengths are products, so the normalisation factorises per input; normalising
        // each input first keeps far-out inputs from underflowing the products.
        let n = |m: [f64; 3]| {
            let sum: f64 = m.iter().sum();
            m.map(|x| x / sum)
        };
        let (lo1, up1, lo2, up2) = (n(lo1), n(up1), n(lo2), n(up2));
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
        self.basis(x1, x2).iter().map(|v| v * v).sum()
    }

    /// Lower and upper memberships of the three sets at `x`.
    #[inline]
    fn memberships(&self, x: f64) -> ([f64; 3], [f64; 3]) {
        let kl = -0.5 / (self.sigma_lower * self.sigma_lower);
        let ku = -0.5 / (self.sigma_upper * self.sigma_upper);
        let mut lo = [0.0; 3];
        let mut up = [0.0; 3];
        for i in 0..3 {
            let d = x - self.centres[i];
            let d2 = d * d;
            lo[i] = (kl * d2).exp();
            up[i] = (ku * d2).exp();
        }
        // Far from every centre the memberships underflow; the limit is the nearest set.
        if lo.iter().sum::<f64>() == 0.0 || up.iter().sum::<f64>() == 0.0 {
            let near = if x < self.centres[1] { 0 } else { 2 };
            lo = [0.0; 3];
            up = [0.0; 3];
            lo[near] = 1.0;
            up[near] = 1.0;
        }
        (lo, up)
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

    #[test]
    fn lower_membership_below_upper() {
        let b = It2Basis::default();
        for k in -100..100 {
            let (lo, up) = b.memberships(k as f64 * 0.05);
            assert!(lo.iter().zip(up.iter()).all(|(l, u)| l <= u));
        }
    }

    #[test]
    fn extremes_concentrate_on_one_rule() {
        let b = It2Basis::default();
        assert!(b.norm_sq(0.0, 0.0) < 0.3);
        assert!(b.norm_sq(1e3, -1e3) > 0.999);
    }
}

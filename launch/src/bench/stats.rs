//! Medians and least-squares fits of µs per step against N.

use serde::Serialize;

/// Median of the finite values (mean of the middle two for an even count); None if none.
pub fn median(xs: impl IntoIterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    })
}

/// `y = a + b·x` by least squares, with the coefficient of determination R².
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LinearFit {
    /// Intercept: µs per step at N = 0 (the fixed cost of a step).
    pub a: f64,
    /// Slope: µs per step per UAV.
    pub b: f64,
    pub r2: f64,
    pub points: usize,
}

impl LinearFit {
    /// None for fewer than two distinct x.
    pub fn of(pts: &[(f64, f64)]) -> Option<Self> {
        let n = pts.len() as f64;
        if pts.len() < 2 {
            return None;
        }
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
        if sxx <= 0.0 {
            return None;
        }
        let b = sxy / sxx;
        let a = my - b * mx;
        let ss_res: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
        let r2 = if syy > 0.0 { 1.0 - ss_res / syy } else { 1.0 };
        Some(Self {
            a,
            b,
            r2,
            points: pts.len(),
        })
    }

    pub fn at(&self, x: f64) -> f64 {
        self.a + self.b * x
    }
}

/// Growth exponent between the two largest N: `log(y₂/y₁) / log(N₂/N₁)`; 1 is linear. The
/// largest N tell whether the cost per UAV grows, whatever the fixed cost at small N.
pub fn tail_exponent(pts: &[(f64, f64)]) -> Option<f64> {
    let mut v: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (p1, p2) = match v.as_slice() {
        [.., p1, p2] if p2.0 > p1.0 => (*p1, *p2),
        _ => return None,
    };
    Some((p2.1 / p1.1).ln() / (p2.0 / p1.0).ln())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_odd_even_and_empty() {
        assert_eq!(median([3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median([4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median([f64::NAN]), None);
    }

    #[test]
    fn fit_recovers_a_line() {
        let f = LinearFit::of(&[(3.0, 16.0), (10.0, 30.0), (100.0, 210.0)]).unwrap();
        assert!((f.a - 10.0).abs() < 1e-9 && (f.b - 2.0).abs() < 1e-9 && (f.r2 - 1.0).abs() < 1e-12);
        assert!(LinearFit::of(&[(3.0, 1.0)]).is_none());
    }

    #[test]
    fn tail_exponent_of_linear_and_quadratic() {
        let lin = tail_exponent(&[(10.0, 10.0), (30.0, 30.0), (100.0, 100.0)]).unwrap();
        let quad = tail_exponent(&[(30.0, 900.0), (100.0, 10_000.0)]).unwrap();
        assert!((lin - 1.0).abs() < 1e-12 && (quad - 2.0).abs() < 1e-12);
    }
}

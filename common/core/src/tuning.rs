//! The fair baseline's search: the value of a mechanism's tunable weight (σ₁ for DETCM and
//! SETCM) from which on, toward more messages, it is as accurate as a reference. Pure: the
//! caller evaluates a weight (an in-process run, in `swarm compare`); this module chooses the
//! weights and the result.
//!
//! Accuracy = one UAV's ITAE, channel by channel relative to the reference's, averaged over the
//! four channels ([`accuracy_ratio`]). ITAE is the Table-2 column in which the mechanisms differ
//! (stale neighbour values show up as late residuals); ISE and RMSE move only in the 3rd–4th
//! digit (model.md §12.1), so "equal RMSE" would be met by any σ₁, even the degenerate one.

use crate::metrics::ChannelMetrics;

/// How far the grid reaches from the scenario's weight (decades).
pub const GRID_DECADES: i32 = 10;
/// Bisection steps in log w (half a decade / 2⁶ ≈ 1.8 %).
pub const BISECTIONS: usize = 6;

/// Mean over the four channels of `ITAE_c / ITAE_c(reference)` (1 = as accurate as the
/// reference; channels whose reference ITAE is 0 are skipped).
pub fn accuracy_ratio(m: &[&ChannelMetrics; 4], reference: &[&ChannelMetrics; 4]) -> f64 {
    let ratios: Vec<f64> = (0..4)
        .filter(|&c| reference[c].tracking.itae > 0.0)
        .map(|c| m[c].tracking.itae / reference[c].tracking.itae)
        .collect();
    if ratios.is_empty() {
        1.0
    } else {
        ratios.iter().sum::<f64>() / ratios.len() as f64
    }
}

/// `max_c |RMSE_c / RMSE_c(reference) − 1|` (how flat RMSE is).
pub fn rmse_spread(m: &[&ChannelMetrics; 4], reference: &[&ChannelMetrics; 4]) -> f64 {
    (0..4)
        .filter(|&c| reference[c].rmse > 0.0)
        .map(|c| (m[c].rmse / reference[c].rmse - 1.0).abs())
        .fold(0.0, f64::max)
}

/// One evaluated weight, as the search sees it.
pub trait Candidate: Clone {
    /// The weight evaluated.
    fn weight(&self) -> f64;
    /// It meets the target.
    fn passes(&self) -> bool;
    /// How far from the target it is (smaller is better), None when it does not count (a run
    /// that diverged): the most accurate point is chosen when none passes for good.
    fn miss(&self) -> Option<f64>;
}

/// The outcome of a search.
#[derive(Clone, Debug, PartialEq)]
pub struct Found<P> {
    pub chosen: P,
    /// False when no grid point passes for good; `chosen` is then the most accurate one.
    pub reached: bool,
    /// The log grid `start · 10^(±j/2)`, j = 0..=2·GRID_DECADES, toward more messages.
    pub sweep: Vec<P>,
    /// Bisection steps between the last failing and the first passing grid point, then the
    /// rounded value if it was tried.
    pub refinements: Vec<P>,
}

/// Finds the weight from which on, toward more messages (larger weights when `up`, smaller
/// otherwise), every value passes: the first grid point after which every grid point passes
/// (robust to the non-monotone region near few messages, where a few late events can make
/// things worse), refined by bisection in log w, then rounded to three significant digits away
/// from the failing side if that still passes. `at` evaluates one weight.
pub fn search<P: Candidate, E>(start: f64, up: bool, mut at: impl FnMut(f64) -> Result<P, E>) -> Result<Found<P>, E> {
    let exponent = |j: i32| if up { j as f64 / 2.0 } else { -(j as f64) / 2.0 };
    let sweep = (0..=2 * GRID_DECADES)
        .map(|j| at(start * 10f64.powf(exponent(j))))
        .collect::<Result<Vec<_>, _>>()?;
    let mut refinements = Vec::new();
    let (chosen, reached) = match first_stable(&sweep, P::passes) {
        None => {
            let best = sweep
                .iter()
                .filter_map(|p| p.miss().map(|m| (m, p)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, p)| p)
                .unwrap_or(&sweep[sweep.len() - 1]);
            (best.clone(), false)
        }
        Some(0) => (sweep[0].clone(), true),
        Some(i) => (refine(&sweep[i - 1], &sweep[i], up, &mut at, &mut refinements)?, true),
    };
    Ok(Found {
        chosen,
        reached,
        sweep,
        refinements,
    })
}

/// Bisects between the failing grid point `fail` and the passing `pass` next to it, then tries
/// the passing end rounded to three digits toward `fail` (a value that reads well), as long as
/// it stays inside the interval. Every evaluation is pushed onto `tried`.
fn refine<P: Candidate, E>(
    fail: &P,
    pass: &P,
    up: bool,
    at: &mut impl FnMut(f64) -> Result<P, E>,
    tried: &mut Vec<P>,
) -> Result<P, E> {
    let (mut lo, mut hi) = (fail.weight(), pass.clone());
    for _ in 0..BISECTIONS {
        let mid = at((lo * hi.weight()).sqrt())?;
        tried.push(mid.clone());
        if mid.passes() {
            hi = mid;
        } else {
            lo = mid.weight();
        }
    }
    let (round, inside) = if up {
        let r = round_up_3(hi.weight());
        (r, r < pass.weight())
    } else {
        let r = round_down_3(hi.weight());
        (r, r > pass.weight())
    };
    if inside && round != hi.weight() {
        let p = at(round)?;
        tried.push(p.clone());
        if p.passes() {
            hi = p;
        }
    }
    Ok(hi)
}

/// The first index of `sweep` from which on every point passes.
pub fn first_stable<P>(sweep: &[P], passes: impl Fn(&P) -> bool) -> Option<usize> {
    (0..sweep.len()).find(|&i| sweep[i..].iter().all(&passes))
}

/// `x` rounded up to three significant digits (a value that reads well in a scenario file).
pub fn round_up_3(x: f64) -> f64 {
    round_3(x, f64::ceil)
}

/// `x` rounded down to three significant digits.
pub fn round_down_3(x: f64) -> f64 {
    round_3(x, f64::floor)
}

fn round_3(x: f64, toward: fn(f64) -> f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let unit = 10f64.powi(x.log10().floor() as i32 - 2);
    let r = toward(x / unit) * unit;
    format!("{r:.2e}").parse().unwrap_or(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::table2::Table2Row;

    fn metrics(itae: [f64; 4], rmse: [f64; 4]) -> [ChannelMetrics; 4] {
        std::array::from_fn(|c| ChannelMetrics {
            tracking: Table2Row {
                itae: itae[c],
                ..Table2Row::default()
            },
            rmse: rmse[c],
            ..ChannelMetrics::default()
        })
    }

    fn channels(m: &[ChannelMetrics; 4]) -> [&ChannelMetrics; 4] {
        [&m[0], &m[1], &m[2], &m[3]]
    }

    #[test]
    fn ratio_is_the_mean_relative_itae() {
        let r = metrics([2.0, 4.0, 1.0, 0.0], [1.0; 4]);
        let m = metrics([3.0, 4.0, 1.0, 7.0], [1.0, 1.02, 0.97, 1.0]);
        // (1.5 + 1 + 1) / 3; the zero-ITAE channel is skipped.
        assert!((accuracy_ratio(&channels(&m), &channels(&r)) - 3.5 / 3.0).abs() < 1e-15);
        assert!((rmse_spread(&channels(&m), &channels(&r)) - 0.03).abs() < 1e-12);
        assert_eq!(accuracy_ratio(&channels(&r), &channels(&r)), 1.0);
    }

    #[test]
    fn rounding_keeps_three_digits() {
        assert_eq!(round_up_3(25_412.7), 25_500.0);
        assert_eq!(round_up_3(0.001), 0.001);
        assert_eq!(round_up_3(3.162_277_66), 3.17);
        assert!(round_up_3(123.0) >= 123.0);
        assert_eq!(round_down_3(25_412.7), 25_400.0);
        assert_eq!(round_down_3(3.162_277_66), 3.16);
        assert_eq!(round_down_3(0.001), 0.001);
    }

    /// A weight and whether it passes; its miss is the distance to a goal weight.
    #[derive(Clone, Debug, PartialEq)]
    struct Pt {
        w: f64,
        pass: bool,
        miss: Option<f64>,
    }

    impl Candidate for Pt {
        fn weight(&self) -> f64 {
            self.w
        }
        fn passes(&self) -> bool {
            self.pass
        }
        fn miss(&self) -> Option<f64> {
            self.miss
        }
    }

    fn eval(pass: impl Fn(f64) -> bool) -> impl FnMut(f64) -> Result<Pt, ()> {
        move |w| {
            Ok(Pt {
                w,
                pass: pass(w),
                miss: Some((w - 7.0).abs()),
            })
        }
    }

    #[test]
    fn the_first_stable_point_skips_an_early_lucky_pass() {
        let v = [true, false, true, true];
        assert_eq!(first_stable(&v, |p| *p), Some(2));
        assert_eq!(first_stable(&[false, false], |p: &bool| *p), None);
        assert_eq!(first_stable(&[true, true], |p: &bool| *p), Some(0));
    }

    #[test]
    fn the_search_finds_a_threshold_upward_and_downward() {
        // Passes from w = 25 on (more messages upward): the grid brackets it in [10, 31.6].
        let f = search(1.0, true, eval(|w| w >= 25.0)).unwrap();
        assert!(f.reached && f.chosen.pass);
        assert_eq!(f.sweep.len(), 2 * GRID_DECADES as usize + 1);
        assert!(f.chosen.w >= 25.0 && f.chosen.w < 25.0 * 1.02, "{}", f.chosen.w);
        let three_digits: f64 = format!("{:.2e}", f.chosen.w).parse().unwrap();
        assert_eq!(f.chosen.w, three_digits);
        assert!(f.refinements.len() >= BISECTIONS);
        // Passes below w = 0.04 (more messages downward).
        let f = search(1.0, false, eval(|w| w <= 0.04)).unwrap();
        assert!(
            f.reached && f.chosen.w <= 0.04 && f.chosen.w > 0.04 / 1.02,
            "{}",
            f.chosen.w
        );
        // Passing at the start: nothing to refine.
        let f = search(1.0, true, eval(|_| true)).unwrap();
        assert_eq!((f.chosen.w, f.refinements.len()), (1.0, 0));
    }

    #[test]
    fn without_a_stable_pass_the_most_accurate_point_is_chosen() {
        // Passes at one grid point only (10^0.5), then never again.
        let f = search(1.0, true, eval(|w| (w - 10f64.sqrt()).abs() < 1e-9)).unwrap();
        assert!(!f.reached);
        // The goal is w = 7: the closest grid point is 10.
        assert_eq!(f.chosen.w, 10.0);
        assert!(f.refinements.is_empty());
        let failed: Result<Found<Pt>, &str> = search(1.0, true, |_| Err("run failed"));
        assert_eq!(failed.unwrap_err(), "run failed");
    }
}

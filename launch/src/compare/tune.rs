//! The fair baseline: the value of a mechanism's declared tunable weight (σ₁ for DETCM and
//! SETCM) at which it is as accurate as DSTCM, found with in-process runs (a 30 s paper run is
//! ~20 ms of compute, no files).
//!
//! Accuracy = UAV 2's ITAE, channel by channel relative to DSTCM's, averaged over the four
//! channels ([`accuracy_ratio`]). ITAE is the Table-2 column in which the mechanisms differ
//! (stale neighbour values show up as late residuals); ISE and RMSE move only in the 3rd–4th
//! digit (model.md §12.1), so "equal RMSE" would be met by any σ₁, even the degenerate one.

use std::sync::atomic::{AtomicBool, Ordering};

use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::metrics::{ChannelMetrics, SwarmMetrics};
use dstc_core::model::{Controls, UavState};
use dstc_core::scenario::Scenario;
use dstc_core::sim::{Outcome, StepSink};
use dstc_core::trigger::{Entry, MechanismName, Toward};
use dstc_protocol::run_in_process;
use serde::Serialize;

use super::traj::{SyncMetric, SyncTotals};
use crate::{Failure, ResultExt};

/// The in-process results compare needs.
#[derive(Clone, Debug)]
pub struct Eval {
    /// Per UAV, the four channels' metrics (as in `summary.json`).
    pub metrics: Vec<[ChannelMetrics; 4]>,
    pub broadcasts_sent: u64,
    pub sync: SyncTotals,
    /// `None` when the run completed; else the time of the divergence (s).
    pub diverged_at_s: Option<f64>,
}

/// Metrics and the sync metric of every step, nothing kept.
struct Sink {
    metrics: SwarmMetrics,
    sync: SyncMetric,
    e: Vec<[f64; 4]>,
}

impl StepSink for Sink {
    fn step(
        &mut self,
        k: u64,
        _: &[UavState],
        tels: &[Telemetry],
        _: &[Controls],
        alive: &[bool],
        last: bool,
    ) -> std::io::Result<()> {
        if last {
            return Ok(());
        }
        for (i, tel) in tels.iter().enumerate() {
            if alive[i] {
                self.metrics.add(i as u32 + 1, k, tel);
            }
            self.e[i] = tel.e;
        }
        self.sync.add(k, &self.e);
        Ok(())
    }
    fn broadcast(&mut self, _: &Broadcast) -> std::io::Result<()> {
        Ok(())
    }
}

/// Runs `s` in-process.
pub fn evaluate(s: &Scenario) -> Result<Eval, Failure> {
    let r = s.resolve().or_input()?;
    let sc = &r.scenario;
    let mut sink = Sink {
        metrics: SwarmMetrics::new(sc.agents, sc.dt, sc.metrics.window_s, sc.metrics.settle_band, r.steps),
        sync: SyncMetric::of(&r),
        e: vec![[0.0; 4]; sc.agents],
    };
    let res = run_in_process(&r, &[], &mut sink, |_| {}).run_context(|| "in-process run")?;
    Ok(Eval {
        metrics: sink.metrics.finish(),
        broadcasts_sent: res.broadcasts_sent,
        sync: sink.sync.totals(),
        diverged_at_s: match res.outcome {
            Outcome::Completed => None,
            Outcome::Diverged(d) => Some(d.t),
        },
    })
}

/// The UAV the tables look at: UAV 2 (the paper's), or UAV 1 alone.
pub fn focus_uav(agents: usize) -> usize {
    if agents >= 2 {
        2
    } else {
        1
    }
}

/// Mean over the four channels of `ITAE_c / ITAE_c(reference)` (1 = as accurate as the
/// reference; channels whose reference ITAE is 0 are skipped).
pub fn accuracy_ratio(m: &[&ChannelMetrics; 4], reference: &[&ChannelMetrics; 4]) -> f64 {
    let ratios: Vec<f64> = (0..4)
        .filter(|&c| reference[c].itae > 0.0)
        .map(|c| m[c].itae / reference[c].itae)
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

fn channels(m: &[ChannelMetrics; 4]) -> [&ChannelMetrics; 4] {
    [&m[0], &m[1], &m[2], &m[3]]
}

/// One evaluated weight.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point {
    /// The weight's value (`sigma1` in tables.json, whatever the weight).
    #[serde(rename = "sigma1")]
    pub weight: f64,
    pub broadcasts_sent: u64,
    /// [`accuracy_ratio`] against DSTCM; ∞ for a diverged run.
    pub accuracy_ratio: f64,
    pub rmse_spread: f64,
    pub sync_after_tf: [f64; 4],
    pub completed: bool,
    pub passes: bool,
}

/// The result of a search for one mechanism.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tuning {
    pub mechanism: String,
    /// The tuned parameter's dotted scenario path, e.g. `controller.trigger.sigma1`.
    pub parameter: String,
    /// How the report writes it, e.g. `σ₁`.
    pub symbol: String,
    /// The value chosen for the tuned run (`sigma1` in tables.json, whatever the weight).
    #[serde(rename = "sigma1")]
    pub weight: f64,
    /// False when no value of the sweep reached the target; the most accurate point is used then.
    pub reached: bool,
    pub chosen: Point,
    /// The log grid `w(scenario) · 10^(±j/2)`, j = 0..=GRID_DECADES·2, toward more messages.
    pub sweep: Vec<Point>,
    /// Bisection steps between the last failing and the first passing grid point.
    pub refinements: Vec<Point>,
}

/// How far the grid reaches from the scenario's weight (decades).
const GRID_DECADES: i32 = 10;
/// Bisection steps in log w (half a decade / 2⁶ ≈ 1.8 %).
const BISECTIONS: usize = 6;

/// The target a tuning must meet.
pub struct Target<'a> {
    pub reference: &'a [ChannelMetrics; 4],
    /// Index of the focus UAV (0-based).
    pub focus: usize,
    /// Accuracy ratio allowed above 1.
    pub tolerance: f64,
}

impl Target<'_> {
    fn point(&self, weight: f64, e: &Eval) -> Point {
        let completed = e.diverged_at_s.is_none();
        let m = channels(&e.metrics[self.focus]);
        let reference = channels(self.reference);
        let ratio = if completed {
            accuracy_ratio(&m, &reference)
        } else {
            f64::INFINITY
        };
        Point {
            weight,
            broadcasts_sent: e.broadcasts_sent,
            accuracy_ratio: ratio,
            rmse_spread: rmse_spread(&m, &reference),
            sync_after_tf: e.sync.after_tf,
            completed,
            passes: completed && ratio <= 1.0 + self.tolerance,
        }
    }
}

/// `base` flying `m`, its tunable weight set to `weight` if given.
pub fn with(base: &Scenario, m: &Entry, weight: Option<f64>) -> Result<Scenario, Failure> {
    let mut s = base.clone();
    s.mechanism = MechanismName::from_static(m.name());
    if let Some(w) = weight {
        s.set_weight(m, w).or_input()?;
    }
    Ok(s)
}

/// The value of `m`'s tunable weight in `s`.
pub fn weight_of(s: &Scenario, m: &Entry) -> Result<f64, Failure> {
    s.weight(m)
        .or_input()?
        .ok_or_else(|| Failure::input(format!("{} declares no tunable weight", m.name())))
}

/// Finds the value of `mechanism`'s declared weight from which on, toward more messages, it
/// stays as accurate as the target: the first grid point after which every grid point passes
/// (robust to the non-monotone region near few messages, where a few late events can make
/// things worse), refined by bisection, then rounded to three significant digits away from
/// the failing side if that still passes.
pub fn tune(base: &Scenario, mechanism: &Entry, target: &Target, stop: &AtomicBool) -> Result<Tuning, Failure> {
    let at = |w: f64| -> Result<Point, Failure> {
        if stop.load(Ordering::SeqCst) {
            return Err(Failure::interrupted("interrupted while tuning"));
        }
        Ok(target.point(w, &evaluate(&with(base, mechanism, Some(w))?)?))
    };
    let s0 = weight_of(base, mechanism)?;
    let up = mechanism.meta().weight.map(|w| w.more_messages) != Some(Toward::Smaller);
    let exponent = |j: i32| if up { j as f64 / 2.0 } else { -(j as f64) / 2.0 };
    let sweep = (0..=2 * GRID_DECADES)
        .map(|j| at(s0 * 10f64.powf(exponent(j))))
        .collect::<Result<Vec<_>, _>>()?;
    let first_stable = first_stable(&sweep, |p| p.passes);
    let mut refinements = Vec::new();
    let (chosen, reached) = match first_stable {
        None => {
            let best = sweep
                .iter()
                .filter(|p| p.completed)
                .min_by(|a, b| a.accuracy_ratio.total_cmp(&b.accuracy_ratio))
                .unwrap_or(&sweep[sweep.len() - 1]);
            (best.clone(), false)
        }
        Some(0) => (sweep[0].clone(), true),
        Some(i) => {
            let (mut lo, mut hi) = (sweep[i - 1].weight, sweep[i].clone());
            for _ in 0..BISECTIONS {
                let mid = at((lo * hi.weight).sqrt())?;
                refinements.push(mid.clone());
                if mid.passes {
                    hi = mid;
                } else {
                    lo = mid.weight;
                }
            }
            let (round, inside) = if up {
                let r = round_up_3(hi.weight);
                (r, r < sweep[i].weight)
            } else {
                let r = round_down_3(hi.weight);
                (r, r > sweep[i].weight)
            };
            if inside && round != hi.weight {
                let p = at(round)?;
                refinements.push(p.clone());
                if p.passes {
                    hi = p;
                }
            }
            (hi, true)
        }
    };
    let w = mechanism.meta().weight.map(|w| (w.key, w.symbol)).unwrap_or_default();
    Ok(Tuning {
        mechanism: mechanism.name().into(),
        parameter: format!("{}.{}", mechanism.table_path(), w.0),
        symbol: w.1.into(),
        weight: chosen.weight,
        reached,
        chosen,
        sweep,
        refinements,
    })
}

/// The first index of `sweep` from which on every point passes.
pub fn first_stable(sweep: &[Point], passes: impl Fn(&Point) -> bool) -> Option<usize> {
    (0..sweep.len()).find(|&i| sweep[i..].iter().all(&passes))
}

/// `x` rounded up to three significant digits (a value that reads well in a scenario file).
pub fn round_up_3(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let unit = 10f64.powi(x.log10().floor() as i32 - 2);
    let up = (x / unit).ceil() * unit;
    format!("{up:.2e}").parse().unwrap_or(up)
}

/// `x` rounded down to three significant digits.
pub fn round_down_3(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let unit = 10f64.powi(x.log10().floor() as i32 - 2);
    let down = (x / unit).floor() * unit;
    format!("{down:.2e}").parse().unwrap_or(down)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dstc_core::trigger::Registry;

    fn metrics(itae: [f64; 4], rmse: [f64; 4]) -> [ChannelMetrics; 4] {
        std::array::from_fn(|c| ChannelMetrics {
            itae: itae[c],
            rmse: rmse[c],
            ..ChannelMetrics::default()
        })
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
    fn rounding_up_keeps_three_digits() {
        assert_eq!(round_up_3(25_412.7), 25_500.0);
        assert_eq!(round_up_3(0.001), 0.001);
        assert_eq!(round_up_3(3.162_277_66), 3.17);
        assert!(round_up_3(123.0) >= 123.0);
        assert_eq!(round_down_3(25_412.7), 25_400.0);
        assert_eq!(round_down_3(3.162_277_66), 3.16);
        assert_eq!(round_down_3(0.001), 0.001);
    }

    /// The search on the real paper scenario (in-process, ~1 s): the tuned DETCM meets the
    /// target, the grid point below it does not, and the paper's σ₁ fires only at t = 0.
    #[test]
    fn tuning_detcm_on_the_paper_scenario() {
        let base = Scenario::default();
        let reference = evaluate(&Scenario {
            mechanism: MechanismName::from_static("dstcm"),
            ..base.clone()
        })
        .unwrap();
        let target = Target {
            reference: &reference.metrics[1],
            focus: 1,
            tolerance: 0.01,
        };
        let detcm = Registry::builtin().get("detcm").unwrap();
        let t = tune(&base, detcm, &target, &AtomicBool::new(false)).unwrap();
        assert_eq!(
            (t.parameter.as_str(), t.symbol.as_str()),
            ("controller.trigger.sigma1", "σ₁")
        );
        assert!(t.reached && t.chosen.passes, "{t:?}");
        assert_eq!(
            t.sweep[0].broadcasts_sent, 12,
            "paper σ₁: 4 signals × 3 UAVs at t = 0 only"
        );
        assert!(!t.sweep[0].passes);
        let i = t.sweep.iter().position(|p| p.weight >= t.weight).unwrap();
        assert!(t.sweep[i..].iter().all(|p| p.passes));
        assert!(i > 0 && !t.sweep[i - 1].passes);
        assert!(t.weight > t.sweep[i - 1].weight);
        // Re-running the chosen σ₁ gives the same point: the search is deterministic.
        let mut s = base.clone();
        s.mechanism = MechanismName::from_static("detcm");
        s.controller.trigger.sigma1 = t.weight;
        assert_eq!(target.point(t.weight, &evaluate(&s).unwrap()), t.chosen);
    }
}

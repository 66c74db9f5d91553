//! The coordinator's side of the IPC floor (`--null-work`): the same role and driver as a real
//! run, which logs no broadcast and times its steps instead. What a floor step costs is the
//! drivers' own work — ports, waits, wake-ups, encoding and decoding — since the agents and
//! the plant run their null roles (`dstc_protocol::null`).

use std::time::Instant;

use anyhow::{bail, Result};
use dstc_core::control::Broadcast;

use crate::coordinator::Keep;

/// The floor's clock: from step `warmup` on, the latency of every step (its start to the
/// states after it) and the wall time of them all. The final step (`last`: nothing broadcast,
/// nothing integrated) is not timed.
pub(crate) struct StepTimes {
    warmup: u64,
    last: u64,
    began: Option<Instant>,
    first: Option<Instant>,
    end: Option<Instant>,
    lat_ns: Vec<u64>,
}

impl StepTimes {
    /// Times steps `warmup..last` of a run whose final step is `last`.
    pub(crate) fn new(warmup: u64, last: u64) -> Result<Self> {
        if warmup >= last {
            bail!("--warmup-steps {warmup} leaves no step to time before the final step {last}");
        }
        Ok(Self {
            warmup,
            last,
            began: None,
            first: None,
            end: None,
            lat_ns: Vec::with_capacity((last - warmup) as usize),
        })
    }

    /// The floor's result as one JSON line: timed steps, µs per step, the per-step latency's
    /// median and 99th percentile (µs), and the broadcast samples the coordinator counted.
    pub(crate) fn line(mut self, broadcasts: u64) -> String {
        let steps = self.lat_ns.len();
        let wall_s = match (self.first, self.end) {
            (Some(a), Some(b)) => (b - a).as_secs_f64(),
            _ => 0.0,
        };
        self.lat_ns.sort_unstable();
        let pct = |p: f64| {
            let i = ((steps as f64 - 1.0) * p).round() as usize;
            self.lat_ns.get(i).copied().unwrap_or(0) as f64 / 1000.0
        };
        format!(
            "{{\"steps\":{steps},\"us_per_step\":{:.1},\"p50_us\":{:.1},\"p99_us\":{:.1},\"broadcasts\":{broadcasts}}}",
            wall_s * 1e6 / steps.max(1) as f64,
            pct(0.5),
            pct(0.99),
        )
    }
}

impl Keep for StepTimes {
    fn counted(&mut self, _b: &Broadcast) -> Result<()> {
        Ok(())
    }
    fn step_begins(&mut self, k: u64) {
        if (self.warmup..self.last).contains(&k) {
            let now = Instant::now();
            self.first.get_or_insert(now);
            self.began = Some(now);
        }
    }
    fn step_ends(&mut self, _k: u64) {
        if let Some(t) = self.began.take() {
            let now = Instant::now();
            self.lat_ns.push((now - t).as_nanos() as u64);
            self.end = Some(now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_the_steps_after_the_warm_up_and_before_the_final_one() {
        let mut t = StepTimes::new(2, 6).unwrap();
        for k in 0..=6 {
            t.step_begins(k);
            t.step_ends(k);
        }
        let line = t.line(9);
        assert!(line.starts_with("{\"steps\":4,\"us_per_step\":"), "{line}");
        assert!(line.ends_with(",\"broadcasts\":9}"), "{line}");
        assert!(StepTimes::new(6, 6).is_err(), "nothing left to time");
    }
}

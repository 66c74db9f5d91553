use crate::control::{Broadcast, Telemetry};
use crate::metrics::SwarmMetrics;
use crate::model::{Controls, UavState};
use crate::scenario::Resolved;

/// One step of every UAV (index `i` is UAV `i + 1`): the states at `t_k` and what the agents
/// (or the failsafe) computed from them.
#[derive(Clone, Copy, Debug)]
pub struct Row<'a> {
    pub states: &'a [UavState],
    pub tels: &'a [Telemetry],
    pub controls: &'a [Controls],
    /// Per UAV: its agent is alive (a dead one's row is the failsafe's).
    pub alive: &'a [bool],
}

/// Where a run's steps and broadcasts go.
pub trait StepSink {
    /// The row of step `k`. `last` marks the final row (`k = steps`), which has no integration
    /// after it.
    fn step(&mut self, k: u64, row: &Row<'_>, last: bool) -> std::io::Result<()>;
    /// A broadcast, as it leaves its sender.
    fn broadcast(&mut self, b: &Broadcast) -> std::io::Result<()>;
}

/// Discards everything (for benchmarks of the compute alone).
#[derive(Default)]
pub struct NullSink;

impl StepSink for NullSink {
    fn step(&mut self, _: u64, _: &Row<'_>, _: bool) -> std::io::Result<()> {
        Ok(())
    }
    fn broadcast(&mut self, _: &Broadcast) -> std::io::Result<()> {
        Ok(())
    }
}

/// Keeps a run in memory: every row's telemetry, every broadcast, and the metrics (for tests).
pub struct Trace {
    pub rows: Vec<(u64, u32, UavState, Telemetry)>,
    pub broadcasts: Vec<Broadcast>,
    pub metrics: SwarmMetrics,
}

impl Trace {
    pub fn new(r: &Resolved) -> Self {
        let s = &r.scenario;
        Self {
            rows: vec![],
            broadcasts: vec![],
            metrics: SwarmMetrics::new(s.agents, s.dt, s.metrics.window_s, s.metrics.settle_band, r.steps),
        }
    }
}

impl StepSink for Trace {
    fn step(&mut self, k: u64, row: &Row<'_>, last: bool) -> std::io::Result<()> {
        for (i, tel) in row.tels.iter().enumerate() {
            self.rows.push((k, i as u32 + 1, row.states[i], *tel));
            if !last && row.alive[i] {
                self.metrics.add(i as u32 + 1, k, tel);
            }
        }
        Ok(())
    }
    fn broadcast(&mut self, b: &Broadcast) -> std::io::Result<()> {
        self.broadcasts.push(*b);
        Ok(())
    }
}

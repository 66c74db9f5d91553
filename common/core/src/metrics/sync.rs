//! The synchronisation metric: how far the UAVs' tracking errors disagree over the graph.

use serde::Serialize;

use crate::scenario::Resolved;

/// Per channel: velocity (m/s), roll, pitch, yaw (deg).
pub type PerChannel = [f64; 4];

/// `S_c = ∫ Σ_{(i,j)∈E, i<j} a_ij |e_{i,c} − e_{j,c}| dt` — how far the UAVs' tracking errors
/// disagree, summed over the graph's edges (m/s·s, deg·s). `after_tf` integrates from each
/// channel's prescribed time `T_f` on: before it the envelopes force each UAV along a path set
/// by its own initial error, so the transient part says little about communication.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SyncTotals {
    pub full: PerChannel,
    pub after_tf: PerChannel,
}

/// Accumulates [`SyncTotals`] step by step; the same code for in-process runs and CSV files,
/// in the same order, so both give the same bits.
#[derive(Clone, Debug)]
pub struct SyncMetric {
    /// `(i, j, a_ij)`, 0-based, `i < j`.
    edges: Vec<(usize, usize, f64)>,
    dt: f64,
    t_f_s: PerChannel,
    totals: SyncTotals,
}

impl SyncMetric {
    /// The metric over the graph `neighbours` (per UAV, its 1-based neighbours and weights),
    /// with step `dt` and each channel's prescribed time `t_f_s`.
    pub fn new(neighbours: &[Vec<(u32, f64)>], dt: f64, t_f_s: PerChannel) -> Self {
        let mut edges = Vec::new();
        for (i, nb) in neighbours.iter().enumerate() {
            for &(j, a) in nb {
                let j = j as usize - 1;
                if j > i {
                    edges.push((i, j, a));
                }
            }
        }
        Self {
            edges,
            dt,
            t_f_s,
            totals: SyncTotals::default(),
        }
    }

    /// The metric of a resolved scenario: its graph, `Δt` and prescribed times.
    pub fn of(r: &Resolved) -> Self {
        let c = &r.scenario.controller;
        let (v, a) = (c.velocity.t_f, c.attitude.t_f);
        Self::new(&r.graph.neighbours, r.scenario.dt, [v, a, a, a])
    }

    /// Adds step `k`: `e[i]` = the raw errors of UAV `i + 1`.
    pub fn add(&mut self, k: u64, e: &[[f64; 4]]) {
        let t = k as f64 * self.dt;
        for &(i, j, a) in &self.edges {
            for (c, (x, y)) in e[i].iter().zip(&e[j]).enumerate() {
                let d = a * (x - y).abs() * self.dt;
                self.totals.full[c] += d;
                if t >= self.t_f_s[c] {
                    self.totals.after_tf[c] += d;
                }
            }
        }
    }

    pub fn totals(&self) -> SyncTotals {
        self.totals
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3-UAV star: edges (1,2) and (1,3), weight 1.
    fn star() -> Vec<Vec<(u32, f64)>> {
        vec![vec![(2, 1.0), (3, 1.0)], vec![(1, 1.0)], vec![(1, 1.0)]]
    }

    #[test]
    fn sync_metric_sums_each_edge_once() {
        let mut m = SyncMetric::new(&star(), 0.5, [1.0; 4]);
        // t = 0: e = 0, 1, 3 on every channel → |0−1| + |0−3| = 4, × dt = 2.
        m.add(0, &[[0.0; 4], [1.0; 4], [3.0; 4]]);
        // t = 1 (≥ T_f): 1, 1, 2 → 0 + 1 = 1 → 0.5, also after T_f.
        m.add(2, &[[1.0; 4], [1.0; 4], [2.0; 4]]);
        let t = m.totals();
        assert_eq!(t.full, [2.5; 4]);
        assert_eq!(t.after_tf, [0.5; 4]);
    }

    #[test]
    fn weights_scale_the_metric() {
        let nb = vec![vec![(2, 2.5)], vec![(1, 2.5)]];
        let mut m = SyncMetric::new(&nb, 1.0, [0.0; 4]);
        m.add(0, &[[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0]]);
        assert_eq!(m.totals().full, [2.5, 0.0, 0.0, 5.0]);
    }

    #[test]
    fn the_metric_of_a_scenario_uses_its_graph_and_prescribed_times() {
        let r = crate::scenario::Scenario::default().resolve().unwrap();
        let m = SyncMetric::of(&r);
        let c = &r.scenario.controller;
        assert_eq!(
            m.t_f_s,
            [c.velocity.t_f, c.attitude.t_f, c.attitude.t_f, c.attitude.t_f]
        );
        // The paper's star over 3 UAVs: two edges, each once.
        assert_eq!(m.edges.len(), 2);
        assert!(m.edges.iter().all(|&(i, j, _)| i < j));
    }
}

use serde::{Deserialize, Serialize};

use crate::trigger::Neighbours;

/// One agent's broadcast of one step: the values of the channels whose trigger fired
/// (bit c of `mask` set ⇒ `values[c]` is `υ̂_V` for c = 0, `ê_ω,c` in deg/s for c = 1..3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Broadcast {
    /// Sender, 1-based UAV id.
    pub uav: u32,
    /// Step at which the values were sampled.
    pub step: u64,
    pub mask: u8,
    pub values: [f64; 4],
}

impl Broadcast {
    pub fn is_empty(&self) -> bool {
        self.mask == 0
    }
    /// Number of channels carried.
    pub fn count(&self) -> u32 {
        self.mask.count_ones()
    }
}

/// The latest value received from each neighbour (zero-order hold, §9.1); 0 before anything
/// arrived. One entry per neighbour `j` with its weight `a_ij`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NeighbourValues {
    ids: Vec<u32>,
    weights: Vec<f64>,
    held: Vec<[f64; 4]>,
}

impl NeighbourValues {
    /// `neighbours`: `(j, a_ij)` with `a_ij > 0`.
    pub fn new(neighbours: &[(u32, f64)]) -> Self {
        Self {
            ids: neighbours.iter().map(|n| n.0).collect(),
            weights: neighbours.iter().map(|n| n.1).collect(),
            held: vec![[0.0; 4]; neighbours.len()],
        }
    }

    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// Stores the channels a neighbour broadcast; returns false when `b.uav` is no neighbour.
    pub fn apply(&mut self, b: &Broadcast) -> bool {
        let Some(i) = self.ids.iter().position(|&j| j == b.uav) else {
            return false;
        };
        for c in 0..4 {
            if b.mask & (1 << c) != 0 {
                self.held[i][c] = b.values[c];
            }
        }
        true
    }

    /// Drops a neighbour from the consensus terms (it died).
    pub fn remove(&mut self, id: u32) {
        if let Some(i) = self.ids.iter().position(|&j| j == id) {
            self.ids.remove(i);
            self.weights.remove(i);
            self.held.remove(i);
        }
    }

    /// Takes neighbour `id` back (it rejoined), at its place in `graph` (the full neighbour list
    /// `(j, a_ij)` this agent started with) so the summation order is that of the graph. Its
    /// held values start at 0, as at t = 0. No-op if `id` is no neighbour in `graph` or present.
    pub fn restore(&mut self, id: u32, graph: &[(u32, f64)]) {
        if self.ids.contains(&id) {
            return;
        }
        let Some(g) = graph.iter().position(|n| n.0 == id) else {
            return;
        };
        // Insert before the first present neighbour that comes after `id` in the graph.
        let at = self
            .ids
            .iter()
            .position(|j| graph.iter().position(|n| n.0 == *j).is_some_and(|p| p > g))
            .unwrap_or(self.ids.len());
        self.ids.insert(at, id);
        self.weights.insert(at, graph[g].1);
        self.held.insert(at, [0.0; 4]);
    }

    /// Channel `c`'s held values with their weights, as a trigger's context shows them.
    pub fn channel(&self, c: usize) -> Neighbours<'_> {
        Neighbours::new(self, c)
    }

    /// The weights `a_ij` and the held values, neighbour by neighbour.
    pub(crate) fn weights_and_held(&self) -> (&[f64], &[[f64; 4]]) {
        (&self.weights, &self.held)
    }

    /// Consensus terms `Σ_j a_ij (own_c − x̂_j,c)` for the four channels (§6.3, §7.2).
    #[inline]
    pub fn consensus(&self, own: &[f64; 4]) -> [f64; 4] {
        let mut c = [0.0; 4];
        for (w, h) in self.weights.iter().zip(self.held.iter()) {
            for ch in 0..4 {
                c[ch] += w * (own[ch] - h[ch]);
            }
        }
        c
    }
}

/// Broadcasts received but not yet due: a broadcast sampled at step `k` is used from step
/// `k + delay` on (§9.1; default delay 1). Shared by the in-process run and the agent process
/// so both release values at the same steps.
#[derive(Clone, Debug, Default)]
pub struct Inbox {
    delay: u64,
    pending: Vec<Broadcast>,
}

impl Inbox {
    pub fn new(delay: u64, capacity: usize) -> Self {
        Self {
            delay,
            pending: Vec::with_capacity(capacity),
        }
    }

    pub fn push(&mut self, b: Broadcast) {
        self.pending.push(b);
    }

    /// Applies, in arrival order, every pending broadcast due by step `k`.
    pub fn release(&mut self, k: u64, nb: &mut NeighbourValues) {
        let delay = self.delay;
        self.pending.retain(|b| {
            if b.step + delay <= k {
                nb.apply(b);
                false
            } else {
                true
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restore_puts_a_neighbour_back_in_graph_order() {
        let graph = [(1, 1.0), (3, 0.5), (4, 2.0)];
        let mut nb = NeighbourValues::new(&graph);
        nb.apply(&Broadcast {
            uav: 4,
            step: 0,
            mask: 0b1111,
            values: [1.0; 4],
        });
        nb.remove(3);
        nb.remove(1);
        nb.restore(3, &graph);
        nb.restore(1, &graph);
        nb.restore(1, &graph);
        nb.restore(9, &graph);
        assert_eq!(nb, {
            let mut fresh = NeighbourValues::new(&graph);
            fresh.held[2] = [1.0; 4];
            fresh
        });
    }
}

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
    /// The sender's command estimate `ĉ` (m/s, deg) when the scenario has a command estimator
    /// (bit c of `mask` set ⇒ `command[c]` travels with `values[c]`); `None` otherwise.
    pub command: Option<[f64; 4]>,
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
///
/// With a staleness limit (`comm_stale_after_s`, docs/faults.md) a neighbour none of whose
/// values sampled in the last `stale_after` steps has been applied is **stale**: its weight
/// counts as 0 (its consensus terms drop out, as a dead neighbour's do) until a fresher value
/// of it is applied.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NeighbourValues {
    ids: Vec<u32>,
    /// The weights in use: `a_ij`, or 0 while neighbour `j` is stale.
    weights: Vec<f64>,
    /// The graph's `a_ij`.
    graph_weights: Vec<f64>,
    held: Vec<[f64; 4]>,
    /// The neighbours' broadcast command estimates, and per neighbour the channels (bits)
    /// whose estimate has been heard.
    held_command: Vec<[f64; 4]>,
    command_heard: Vec<u8>,
    /// Per neighbour and channel: the sample step of the held value (or the step the agent
    /// started from, before any). A value sampled earlier is out of order and not applied.
    heard: Vec<[u64; 4]>,
    stale_after: Option<u64>,
}

impl NeighbourValues {
    /// `neighbours`: `(j, a_ij)` with `a_ij > 0`.
    pub fn new(neighbours: &[(u32, f64)]) -> Self {
        Self {
            ids: neighbours.iter().map(|n| n.0).collect(),
            weights: neighbours.iter().map(|n| n.1).collect(),
            graph_weights: neighbours.iter().map(|n| n.1).collect(),
            held: vec![[0.0; 4]; neighbours.len()],
            held_command: vec![[0.0; 4]; neighbours.len()],
            command_heard: vec![0; neighbours.len()],
            heard: vec![[0; 4]; neighbours.len()],
            stale_after: None,
        }
    }

    /// The agent starts at step `k` (0, or a restart's step): its staleness clocks start there.
    pub fn start_at(&mut self, k: u64) {
        self.heard.iter_mut().for_each(|h| *h = [k; 4]);
    }

    /// Neighbours whose newest applied value is older than `steps` become stale.
    pub fn set_stale_after(&mut self, steps: Option<u64>) {
        self.stale_after = steps;
    }

    /// Marks the stale neighbours at step `k` (no-op without a staleness limit); returns how
    /// many are stale.
    pub fn update_staleness(&mut self, k: u64) -> u64 {
        let Some(limit) = self.stale_after else {
            return 0;
        };
        let mut stale = 0;
        for ((w, g), h) in self.weights.iter_mut().zip(&self.graph_weights).zip(&self.heard) {
            let newest = h.iter().copied().max().unwrap_or(0);
            if k.saturating_sub(newest) > limit {
                *w = 0.0;
                stale += 1;
            } else {
                *w = *g;
            }
        }
        stale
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
            if b.mask & (1 << c) != 0 && b.step >= self.heard[i][c] {
                self.held[i][c] = b.values[c];
                if let Some(cmd) = &b.command {
                    self.held_command[i][c] = cmd[c];
                    self.command_heard[i] |= 1 << c;
                }
                self.heard[i][c] = b.step;
            }
        }
        true
    }

    /// Drops a neighbour from the consensus terms (it died).
    pub fn remove(&mut self, id: u32) {
        if let Some(i) = self.ids.iter().position(|&j| j == id) {
            self.ids.remove(i);
            self.weights.remove(i);
            self.graph_weights.remove(i);
            self.held.remove(i);
            self.held_command.remove(i);
            self.command_heard.remove(i);
            self.heard.remove(i);
        }
    }

    /// Takes neighbour `id` back (it rejoined at step `k`), at its place in `graph` (the full
    /// neighbour list `(j, a_ij)` this agent started with) so the summation order is that of
    /// the graph. Its held values start at 0, as at t = 0, its staleness clock at `k`. No-op if
    /// `id` is no neighbour in `graph` or present.
    pub fn restore(&mut self, id: u32, graph: &[(u32, f64)], k: u64) {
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
        self.graph_weights.insert(at, graph[g].1);
        self.held.insert(at, [0.0; 4]);
        self.held_command.insert(at, [0.0; 4]);
        self.command_heard.insert(at, 0);
        self.heard.insert(at, [k; 4]);
    }

    /// Channel `c`'s held values with their weights, as a trigger's context shows them.
    pub fn channel(&self, c: usize) -> Neighbours<'_> {
        Neighbours::new(self, c)
    }

    /// The weights `a_ij` and the held values, neighbour by neighbour.
    pub(crate) fn weights_and_held(&self) -> (&[f64], &[[f64; 4]]) {
        (&self.weights, &self.held)
    }

    /// The weights in use with each neighbour's held command estimates and the channels
    /// (bit c) on which one has been heard.
    pub fn weighted_commands(&self) -> impl Iterator<Item = (f64, &[f64; 4], u8)> {
        let heard = self.command_heard.iter().copied();
        self.weights
            .iter()
            .copied()
            .zip(self.held_command.iter())
            .zip(heard)
            .map(|((w, c), h)| (w, c, h))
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
/// `k + delay` on (§9.1; default delay 1), later on a link with a `link-delay` fault. Shared by
/// the in-process run and the agent process so both release values at the same steps.
#[derive(Clone, Debug, Default)]
pub struct Inbox {
    delay: u64,
    /// (due step, broadcast), in arrival order.
    pending: Vec<(u64, Broadcast)>,
}

impl Inbox {
    pub fn new(delay: u64, capacity: usize) -> Self {
        Self {
            delay,
            pending: Vec::with_capacity(capacity),
        }
    }

    pub fn push(&mut self, b: Broadcast) {
        self.push_delayed(b, 0);
    }

    /// A broadcast due `extra` steps after the delivery delay.
    pub fn push_delayed(&mut self, b: Broadcast, extra: u64) {
        self.pending.push((b.step + self.delay + extra, b));
    }

    /// Forgets what is pending from `sender` (it left the swarm: nothing of its first life may
    /// reach a neighbour after it rejoins).
    pub fn forget(&mut self, sender: u32) {
        self.pending.retain(|(_, b)| b.uav != sender);
    }

    /// Applies, in arrival order, every pending broadcast due by step `k`.
    pub fn release(&mut self, k: u64, nb: &mut NeighbourValues) {
        self.pending.retain(|(due, b)| {
            if *due <= k {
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
            command: None,
        });
        nb.remove(3);
        nb.remove(1);
        nb.restore(3, &graph, 0);
        nb.restore(1, &graph, 0);
        nb.restore(1, &graph, 0);
        nb.restore(9, &graph, 0);
        assert_eq!(nb, {
            let mut fresh = NeighbourValues::new(&graph);
            fresh.held[2] = [1.0; 4];
            fresh
        });
    }

    fn sample(uav: u32, step: u64, mask: u8, v: f64) -> Broadcast {
        Broadcast {
            uav,
            step,
            mask,
            values: [v; 4],
            command: None,
        }
    }

    #[test]
    fn a_neighbour_not_heard_for_longer_than_the_limit_leaves_the_consensus() {
        let mut nb = NeighbourValues::new(&[(1, 1.0), (3, 2.0)]);
        nb.set_stale_after(Some(10));
        nb.apply(&sample(1, 0, 0b1111, 1.0));
        nb.apply(&sample(3, 0, 0b1111, 1.0));
        assert_eq!(nb.update_staleness(10), 0);
        assert_eq!(nb.consensus(&[2.0; 4]), [3.0; 4]);
        // Only neighbour 1 is heard from again (on one channel: any channel counts).
        nb.apply(&sample(1, 5, 0b0001, 1.0));
        assert_eq!(nb.update_staleness(11), 1);
        assert_eq!(nb.consensus(&[2.0; 4]), [1.0; 4], "3's term is gone");
        nb.apply(&sample(3, 11, 0b0001, 1.0));
        assert_eq!(nb.update_staleness(12), 0);
        assert_eq!(nb.consensus(&[2.0; 4]), [3.0; 4], "3 is back with its weight");
        // Without a limit nothing is ever stale.
        nb.set_stale_after(None);
        assert_eq!(nb.update_staleness(1_000_000), 0);
    }

    #[test]
    fn an_older_sample_does_not_overwrite_a_newer_one() {
        let mut nb = NeighbourValues::new(&[(1, 1.0)]);
        let mut inbox = Inbox::new(1, 4);
        inbox.push_delayed(sample(1, 3, 0b1111, 3.0), 10);
        inbox.push(sample(1, 5, 0b1111, 5.0));
        inbox.release(6, &mut nb);
        assert_eq!(nb.consensus(&[0.0; 4]), [-5.0; 4]);
        inbox.release(14, &mut nb);
        assert_eq!(
            nb.consensus(&[0.0; 4]),
            [-5.0; 4],
            "the late sample of step 3 is not used"
        );
        inbox.push(sample(1, 20, 0b1111, 9.0));
        inbox.forget(1);
        inbox.release(30, &mut nb);
        assert_eq!(nb.consensus(&[0.0; 4]), [-5.0; 4], "forgotten");
    }
}

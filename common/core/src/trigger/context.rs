//! What a triggering rule sees at one evaluation: one channel of one UAV at one step.

use std::fmt;

use crate::control::NeighbourValues;
use crate::perf::ChannelOutput;

/// The inputs of one evaluation. The controller fills every field; a driver of a bare trigger
/// (a test, a benchmark) starts from [`Context::new`] and sets what its rule reads.
#[derive(Clone, Copy)]
pub struct Context<'a> {
    /// Time (s) and step index.
    pub t: f64,
    pub k: u64,
    /// Step length (s).
    pub dt: f64,
    /// Index into [`crate::CHANNELS`]: velocity, roll, pitch, yaw.
    pub channel: usize,
    /// The triggered signal now: `υ_V` on the velocity channel, `e_ω` (deg/s) on the others.
    pub x: f64,
    /// `x̂`: the value this signal last broadcast (0 before its first broadcast).
    pub held: f64,
    /// The channel's transform at this step: raw and shifted error, the boundaries `L`, `U`
    /// (the performance envelope), and the transformed error `υ`.
    pub transform: &'a ChannelOutput,
    /// The neighbours' held values of this channel with their weights `a_ij`, as the agent
    /// holds them when it senses (what arrived by then, zero-order hold). The controller always
    /// gives them; `None` only in a context built with [`Context::new`] outside it.
    pub neighbours: Option<Neighbours<'a>>,
    bound: &'a dyn Fn() -> f64,
}

/// A transform of all zeros, for contexts built outside the controller.
const NO_TRANSFORM: ChannelOutput = ChannelOutput {
    e: 0.0,
    big_e: 0.0,
    upper: 0.0,
    lower: 0.0,
    p1: 0.0,
    p2: 0.0,
    pi: 0.0,
    upsilon: 0.0,
    gain_f: 0.0,
    varsigma: 0.0,
    h_s_dot: 0.0,
};

impl<'a> Context<'a> {
    /// A context for value `x` on `channel` at step `k` (time `t`) whose derivative bound is
    /// `bound`; the held value is 0, the transform all zeros, no neighbours.
    pub fn new(k: u64, t: f64, dt: f64, channel: usize, x: f64, bound: &'a dyn Fn() -> f64) -> Self {
        Self {
            t,
            k,
            dt,
            channel,
            x,
            held: 0.0,
            transform: &NO_TRANSFORM,
            neighbours: None,
            bound,
        }
    }

    /// The derivative bound `M_k` of the signal (§9.6), computed on demand: only rules that
    /// need it (self-triggered ones, at their trigger instants) pay for it.
    #[inline]
    pub fn derivative_bound(&self) -> f64 {
        (self.bound)()
    }
}

impl fmt::Debug for Context<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Context")
            .field("t", &self.t)
            .field("k", &self.k)
            .field("channel", &self.channel)
            .field("x", &self.x)
            .field("held", &self.held)
            .field("neighbours", &self.neighbours.map(|n| n.len()))
            .finish_non_exhaustive()
    }
}

/// One channel of the neighbour values an agent holds (zero-order hold, §9.1).
#[derive(Clone, Copy, Debug)]
pub struct Neighbours<'a> {
    all: &'a NeighbourValues,
    channel: usize,
}

impl<'a> Neighbours<'a> {
    pub(crate) fn new(all: &'a NeighbourValues, channel: usize) -> Self {
        Self { all, channel }
    }

    pub fn len(&self) -> usize {
        self.all.ids().len()
    }

    pub fn is_empty(&self) -> bool {
        self.all.ids().is_empty()
    }

    /// The neighbours' UAV ids, in graph order (the order of [`Self::iter`]).
    pub fn ids(&self) -> &'a [u32] {
        self.all.ids()
    }

    /// `(a_ij, x̂_j)` of every neighbour `j`, in graph order.
    pub fn iter(&self) -> impl Iterator<Item = (f64, f64)> + 'a {
        let c = self.channel;
        let (weights, held) = self.all.weights_and_held();
        weights.iter().zip(held.iter()).map(move |(w, h)| (*w, h[c]))
    }

    /// `Σ_j a_ij (own − x̂_j)`: the channel's consensus term for the own value `own`.
    pub fn disagreement(&self, own: f64) -> f64 {
        self.iter().map(|(w, h)| w * (own - h)).sum()
    }
}

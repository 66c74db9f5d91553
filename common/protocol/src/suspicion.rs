//! When the plant starts to suspect a dead agent (docs/faults.md, "Agent death").

use std::time::Duration;

/// How long after a step's release a control may be missing before the plant lists the run's
/// nodes to look for a dead agent.
///
/// A node listing reads every node of the machine (≈ 70 µs each: 70–150 ms at N = 1000), so
/// a check that finds nobody dead is expensive. It must therefore not be set off by agents that
/// are merely slow: a large swarm, grouped agents, a first step on cold caches, or a loaded
/// machine. The window is the largest of:
/// - the floor (`swarm-plant --suspect-ms`, 5 ms), which is the detection latency of a small swarm;
/// - `SLACK` × the slowest recent step (release to last control), as a maximum that decays by
///   1/64 per step;
/// - after a check that found nobody dead, twice the window that set it off. This also decays
///   by 1/64 per step, and the first step starts with `START_FLOORS` × the floor.
///
/// The window is capped at `cap`, so that a check still comes well before the step's deadline.
#[derive(Clone, Debug)]
pub struct Suspicion {
    floor: Duration,
    cap: Duration,
    slowest: Duration,
    penalty: Duration,
}

/// A live agent's step may take this many times the slowest recent one before it is suspected.
pub const SLACK: u32 = 4;
/// The first step's window, in floors: every agent's first step runs on cold caches.
pub const START_FLOORS: u32 = 20;

impl Suspicion {
    /// A plant whose suspicion starts at `floor` and never exceeds `cap` (≥ `floor`).
    pub fn new(floor: Duration, cap: Duration) -> Self {
        Self {
            floor,
            cap: cap.max(floor),
            slowest: Duration::ZERO,
            penalty: floor * START_FLOORS,
        }
    }

    /// How long after the release of the current step a missing control is suspected.
    pub fn window(&self) -> Duration {
        self.floor.max(self.slowest * SLACK).max(self.penalty).min(self.cap)
    }

    /// A step whose controls all came `took` after its release, with no node listing.
    pub fn step_completed(&mut self, took: Duration) {
        self.slowest = took.max(decay(self.slowest));
        self.penalty = decay(self.penalty);
    }

    /// A node listing found no dead agent: the wait was too short for this swarm.
    pub fn false_alarm(&mut self) {
        self.penalty = (self.window() * 2).max(self.penalty).min(self.cap);
    }
}

/// `d` less 1/64 of itself: one step of a decaying maximum.
fn decay(d: Duration) -> Duration {
    d.saturating_sub(d / 64)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    /// Steps until `s` has come back to `floor`.
    fn steps_to_floor(s: &mut Suspicion, took: Duration, floor: Duration) -> usize {
        (1..10_000)
            .find(|_| {
                s.step_completed(took);
                s.window() <= floor
            })
            .expect("decays back to the floor")
    }

    #[test]
    fn a_small_fast_swarm_is_suspected_after_the_floor_once_started() {
        let mut s = Suspicion::new(5 * MS, 500 * MS);
        assert_eq!(s.window(), 100 * MS, "the first step waits 20 floors");
        // Steps of 20 µs: back to the floor within a few hundred steps, where it stays.
        let n = steps_to_floor(&mut s, Duration::from_micros(20), 5 * MS);
        assert!((100..400).contains(&n), "{n} steps");
        for _ in 0..1000 {
            s.step_completed(Duration::from_micros(20));
        }
        assert_eq!(s.window(), 5 * MS);
    }

    #[test]
    fn slow_steps_widen_the_window_and_it_recovers() {
        let mut s = Suspicion::new(5 * MS, 500 * MS);
        for _ in 0..500 {
            s.step_completed(3 * MS);
        }
        // A live 3 ms step is never suspected, and a 12 ms one not at once either.
        assert_eq!(s.window(), 12 * MS);
        // One 40 ms spike widens it to 160 ms, which decays back.
        s.step_completed(40 * MS);
        assert_eq!(s.window(), 160 * MS);
        let n = steps_to_floor(&mut s, Duration::from_micros(50), 5 * MS);
        assert!((150..300).contains(&n), "{n} steps");
    }

    #[test]
    fn a_false_alarm_doubles_the_window_up_to_the_cap() {
        let mut s = Suspicion::new(5 * MS, 100 * MS);
        for _ in 0..1000 {
            s.step_completed(Duration::from_micros(50));
        }
        assert_eq!(s.window(), 5 * MS);
        s.false_alarm();
        assert_eq!(s.window(), 10 * MS);
        s.false_alarm();
        assert_eq!(s.window(), 20 * MS);
        for _ in 0..10 {
            s.false_alarm();
        }
        assert_eq!(s.window(), 100 * MS, "capped");
        s.step_completed(Duration::from_micros(50));
        assert!(s.window() < 100 * MS, "and decaying again");
    }

    #[test]
    fn the_cap_is_never_below_the_floor() {
        let s = Suspicion::new(5 * MS, MS);
        assert_eq!(s.window(), 5 * MS);
    }
}

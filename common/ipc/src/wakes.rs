//! Counting the wake-ups of a driver's step loop: what its notifiers sent, how its waits
//! returned (the transport counts both), and which of the returned waits found nothing new
//! (the driver sees that). The result goes into the process's report
//! (`dstc_rundir::report::Wakeups`) and into one debug line at the end.

use dstc_rundir::report::Wakeups;
use dstc_transport::WaitCounts;

/// The counts of one step loop, from [`WakeCount::begin`] on.
#[derive(Debug)]
pub(crate) struct WakeCount {
    sent: u64,
    waited: WaitCounts,
    steps: u64,
    empty: u64,
}

impl WakeCount {
    /// Starts counting: `sent` is what the process's notifiers have sent so far, `waited` its
    /// waiter's counts now.
    pub(crate) fn begin(sent: u64, waited: WaitCounts) -> Self {
        Self {
            sent,
            waited,
            steps: 0,
            empty: 0,
        }
    }

    /// One more step of the loop.
    pub(crate) fn step(&mut self) {
        self.steps += 1;
    }

    /// A wait returned with a notification, and the reads after it found nothing new.
    pub(crate) fn nothing_new(&mut self) {
        self.empty += 1;
    }

    /// Stops counting (`sent`, `waited`: as in [`Self::begin`], now) and logs the counts per
    /// step at debug level.
    pub(crate) fn end(&self, sent: u64, waited: WaitCounts) -> Wakeups {
        let w = waited.since(self.waited);
        let wakeups = Wakeups {
            steps: self.steps,
            sent: sent.saturating_sub(self.sent),
            received: w.notified,
            pending: w.pending,
            empty: self.empty,
        };
        let [sent, received, empty] = wakeups.per_step();
        tracing::debug!(
            steps = wakeups.steps,
            sent_per_step = sent,
            received_per_step = received,
            empty_per_step = empty,
            pending = wakeups.pending,
            timed_out = w.timed_out,
            "wake-ups"
        );
        wakeups
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_only_what_came_after_the_beginning() {
        let before = WaitCounts {
            notified: 4,
            pending: 1,
            timed_out: 2,
        };
        let mut c = WakeCount::begin(3, before);
        for _ in 0..10 {
            c.step();
        }
        c.nothing_new();
        let after = WaitCounts {
            notified: 24,
            pending: 2,
            timed_out: 2,
        };
        let w = c.end(13, after);
        assert_eq!(
            w,
            Wakeups {
                steps: 10,
                sent: 10,
                received: 20,
                pending: 1,
                empty: 1
            }
        );
        assert_eq!(w.per_step(), [1.0, 2.0, 0.1]);
    }
}

//! [`Waiter`]: the listener of an event service, with an accurate deadline.

use std::time::{Duration, Instant};

use super::{event_counts, EventFactory, IoxListener};
use crate::error::TransportError;
use crate::flavor::{Flavor, Futex};
use crate::signals;
use crate::{PortCounts, WaitCounts, WaitOutcome, WaitPolicy};

/// How long one kernel wait lasts at most before the waiter looks at its termination flag
/// again: a SIGINT/SIGTERM normally ends the wait at once (EINTR), this only bounds the case
/// where the signal landed just before the wait began.
const SIGNAL_CHECK_PERIOD: Duration = Duration::from_millis(50);

/// Waits for notifications of one event service, with an accurate deadline (with [`Futex`], a
/// futex wait: see the `futex` module; with [`crate::Socket`], iceoryx2's own listener wait).
pub struct Waiter<F: Flavor = Futex> {
    service: String,
    factory: EventFactory<F>,
    policy: WaitPolicy,
    /// Whether SIGINT/SIGTERM end a wait (`TransportConfig::handle_signals`).
    handle_signals: bool,
    listener: IoxListener<F>,
    counted: WaitCounts,
}

impl<F: Flavor> Waiter<F> {
    pub(super) fn new(
        service: String,
        factory: EventFactory<F>,
        policy: WaitPolicy,
        handle_signals: bool,
        listener: IoxListener<F>,
    ) -> Self {
        Self {
            service,
            factory,
            policy,
            handle_signals,
            listener,
            counted: WaitCounts::default(),
        }
    }

    /// How the waits of this waiter have ended so far.
    pub fn counted(&self) -> WaitCounts {
        self.counted
    }

    /// The service name, `<run-id>/wake/<target>`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Current number of notifiers and listeners on the service.
    pub fn counts(&self) -> PortCounts {
        event_counts::<F>(&self.factory)
    }

    pub fn policy(&self) -> WaitPolicy {
        self.policy
    }

    pub fn set_policy(&mut self, policy: WaitPolicy) {
        self.policy = policy;
    }

    fn wait_error(&self, what: &str, e: impl std::error::Error + Send + Sync + 'static) -> TransportError {
        TransportError::Wait {
            service: self.service.clone(),
            source: format!("{what}: {e}").into(),
        }
    }

    /// Consumes every pending notification without blocking; returns how many there were.
    /// No system call: a few atomics in shared memory.
    pub fn drain(&mut self) -> Result<u64, TransportError> {
        self.listener
            .try_wait(|_| {})
            .map_err(|e| self.wait_error("try_wait", e))
    }

    /// Waits until a notification arrives (consuming all pending ones) or `timeout` passes.
    /// Notifications sent before the call are not lost: they make it return at once.
    pub fn wait(&mut self, timeout: Duration) -> Result<WaitOutcome, TransportError> {
        if self.drain()? > 0 {
            self.counted.notified += 1;
            self.counted.pending += 1;
            return Ok(WaitOutcome::Notified);
        }
        let outcome = self.wait_for(timeout)?;
        match outcome {
            WaitOutcome::Notified => self.counted.notified += 1,
            WaitOutcome::TimedOut => self.counted.timed_out += 1,
            WaitOutcome::Interrupted => {}
        }
        Ok(outcome)
    }

    /// [`Self::wait`] once nothing was pending: spins (if the policy says so), then sleeps.
    fn wait_for(&mut self, timeout: Duration) -> Result<WaitOutcome, TransportError> {
        let start = Instant::now();
        if let WaitPolicy::SpinThenBlock(spin) = self.policy {
            let spin = spin.min(timeout);
            while start.elapsed() < spin {
                std::thread::yield_now();
                if self.drain()? > 0 {
                    return Ok(WaitOutcome::Notified);
                }
            }
        }
        loop {
            // Before every sleep (not every poll: it takes a mutex): a SIGINT/SIGTERM that
            // came while this process computed would otherwise be seen only after a slice.
            if self.handle_signals && signals::requested() {
                return Ok(WaitOutcome::Interrupted);
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                return Ok(WaitOutcome::TimedOut);
            }
            let slice = (timeout - elapsed).min(SIGNAL_CHECK_PERIOD);
            match self.listener.timed_wait(|_| {}, slice) {
                Ok(0) => {}
                Ok(_) => return Ok(WaitOutcome::Notified),
                // EINTR: SIGINT/SIGTERM end the wait; any other signal just restarts it.
                Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(self.wait_error("timed_wait", e)),
            }
        }
    }
}

//! The launcher's end of the pauses: it reads them and lets the coordinator go on.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use super::ports::{Ports, LAUNCHER_END};
use super::Paused;
use crate::error::TransportError;
use crate::flavor::{Flavor, Futex};
use crate::Endpoint;

/// The launcher's end of the pauses (its endpoint is
/// [`Role::Launcher`](crate::Role::Launcher)). Open it before the coordinator starts: a pause
/// nobody reads fails the run.
pub struct LauncherLink<F: Flavor = Futex> {
    ports: Ports<F>,
    /// Pauses read but not handed out yet (one wake-up may bring more than one).
    pending: VecDeque<Paused>,
}

impl<F: Flavor> LauncherLink<F> {
    /// Opens (creates) the pause services and the launcher's ports on them.
    pub fn open(ep: &Endpoint<F>) -> Result<Self, TransportError> {
        Ok(Self {
            ports: Ports::open(ep, &LAUNCHER_END)?,
            pending: VecDeque::new(),
        })
    }

    /// The next pause, waiting at most `timeout` for it (None if none came). A malformed
    /// message is skipped with a warning.
    pub fn next_pause(&mut self, timeout: Duration) -> Result<Option<Paused>, TransportError> {
        let start = Instant::now();
        loop {
            let (pending, service) = (&mut self.pending, self.ports.in_service.clone());
            self.ports.drain(|b| match Paused::decode(b) {
                Some(p) => pending.push_back(p),
                None => tracing::warn!(%service, "malformed pause message ({} bytes) skipped", b.len()),
            })?;
            let left = timeout.saturating_sub(start.elapsed());
            if !self.pending.is_empty() || left.is_zero() {
                return Ok(self.pending.pop_front());
            }
            self.ports.wait(left)?;
        }
    }

    /// Lets the coordinator go on from the pause at `step`.
    pub fn go(&mut self, step: u64) -> Result<(), TransportError> {
        self.ports.send(&step.to_le_bytes()).map(|_| ())
    }
}

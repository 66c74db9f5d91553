//! The coordinator's end of the pauses: it holds the run and waits for the launcher's go.

use std::time::{Duration, Instant};

use super::ports::{Ports, COORDINATOR_END};
use super::{PauseError, Paused};
use crate::admin::list_dead_nodes_as;
use crate::error::TransportError;
use crate::flavor::{Flavor, Futex};
use crate::{Endpoint, Role};

/// How long one wait of a pause lasts before the coordinator looks whether the launcher is
/// still there (a dead-node listing scans every node of the machine: not much more often).
const LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// The coordinator's end of the pauses: opened when the run has any.
pub struct PauseLink<F: Flavor = Futex> {
    ports: Ports<F>,
    run_id: String,
    launcher: String,
}

impl<F: Flavor> PauseLink<F> {
    /// Opens the coordinator's ports of the pause services (the launcher created them).
    pub fn open(ep: &Endpoint<F>) -> Result<Self, TransportError> {
        let run_id = ep.config().run_id.clone();
        Ok(Self {
            ports: Ports::open(ep, &COORDINATOR_END)?,
            launcher: format!("{run_id}/{}", Role::Launcher),
            run_id,
        })
    }

    /// Holds the run at `step`: tells the launcher which agents are `dead` and waits for its
    /// go for at most `timeout`.
    pub fn pause(&mut self, step: u64, dead: &[u32], timeout: Duration) -> Result<(), PauseError> {
        let node = self.launcher.clone();
        let mut msg = Paused {
            step,
            dead: dead.to_vec(),
        };
        msg.dead.sort_unstable();
        if self.ports.send(&msg.encode())? == 0 {
            return Err(PauseError::NoLauncher {
                step,
                node,
                service: self.ports.out_service.clone(),
            });
        }
        let start = Instant::now();
        loop {
            let mut go = false;
            self.ports
                .drain(|b| go |= <[u8; 8]>::try_from(b).ok().map(u64::from_le_bytes) == Some(step))?;
            if go {
                return Ok(());
            }
            if self.ports.interrupted() {
                return Err(PauseError::Interrupted { step });
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(PauseError::NoGo { step, node, waited });
            }
            if !self.ports.wait(LIVENESS_PERIOD.min(timeout - waited))? && self.launcher_gone()? {
                return Err(PauseError::LauncherGone { step, node });
            }
        }
    }

    /// The launcher dropped its `go` publisher, or its node is dead.
    fn launcher_gone(&self) -> Result<bool, TransportError> {
        Ok(self.ports.incoming().senders == 0 || list_dead_nodes_as::<F>(&self.run_id)?.contains(&self.launcher))
    }
}

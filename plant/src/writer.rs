//! The plant's trajectory recorder on a thread of its own, off the lockstep path.
//!
//! Formatting a row of `trajectory.csv` (~50 shortest-round-trip floats, ≈ 2.7 µs per UAV and
//! step when the caches are cold) costs five times the integration, and the plant is on the
//! critical path of every step. So the step loop only copies the step into a recycled batch
//! and hands a batch over every few dozen steps (one thread wake-up per batch, not per step);
//! a second thread formats, hashes and accumulates the metrics in the same order as the
//! in-process run (the content is identical, only the thread differs). It keeps the default
//! priority: at SCHED_IDLE it starved behind the spinning waiters, the queue filled and the
//! plant stalled (N = 100: 2.1 ms per step instead of 1.8). The queue is bounded: if the
//! writer falls that far behind, the plant waits for it.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use anyhow::{anyhow, Context, Result};
use common::control::Telemetry;
use common::model::{Controls, UavState};
use common::sim::{TrajectoryRecorder, TrajectoryReport};

/// Consecutive steps' rows of every UAV, flat: step `s` of the batch is `states[s·n..(s+1)·n]`.
#[derive(Default)]
struct Batch {
    steps: Vec<(u64, bool)>,
    states: Vec<UavState>,
    tels: Vec<Telemetry>,
    controls: Vec<Controls>,
    alive: Vec<bool>,
}

impl Batch {
    fn clear(&mut self) {
        self.steps.clear();
        self.states.clear();
        self.tels.clear();
        self.controls.clear();
        self.alive.clear();
    }
}

/// Budget of the queued rows: a few hundred steps at N = 100, a few dozen at N = 1000.
const QUEUE_BYTES: usize = 32 << 20;
/// Rows (UAV-steps) per batch, about: 64 steps at N = 3, 10 at N = 100, 1 from N = 1000.
const BATCH_ROWS: usize = 1000;

/// [`TrajectoryRecorder`] behind a bounded queue of batches and a writer thread.
pub struct BackgroundRecorder {
    tx: Option<SyncSender<Batch>>,
    /// Batches the writer is done with, for reuse (no allocation per step once warm).
    free: Receiver<Batch>,
    writer: Option<JoinHandle<std::io::Result<TrajectoryReport>>>,
    /// The batch being filled.
    batch: Batch,
    batch_steps: usize,
}

impl BackgroundRecorder {
    /// Starts the writer thread for `n` UAVs.
    pub fn start(mut rec: TrajectoryRecorder, n: usize) -> Result<Self> {
        let n = n.max(1);
        let batch_steps = (BATCH_ROWS / n).clamp(1, 64);
        let step_bytes = n * (size_of::<UavState>() + size_of::<Telemetry>() + size_of::<Controls>() + 1);
        let depth = (QUEUE_BYTES / (step_bytes * batch_steps)).clamp(2, 256);
        let (tx, rx) = sync_channel::<Batch>(depth);
        let (free_tx, free) = sync_channel::<Batch>(depth + 2);
        let writer = std::thread::Builder::new()
            .name("trajectory".into())
            .spawn(move || {
                for batch in rx {
                    for (s, &(k, last)) in batch.steps.iter().enumerate() {
                        let rows = s * n..(s + 1) * n;
                        rec.record(
                            k,
                            &batch.states[rows.clone()],
                            &batch.tels[rows.clone()],
                            &batch.controls[rows.clone()],
                            &batch.alive[rows],
                            last,
                        )?;
                    }
                    // The plant may have stopped taking batches back; then this one is dropped.
                    let _ = free_tx.try_send(batch);
                }
                rec.finish()
            })
            .context("starting the trajectory writer thread")?;
        Ok(Self {
            tx: Some(tx),
            free,
            writer: Some(writer),
            batch: Batch::default(),
            batch_steps,
        })
    }

    /// Queues the row of step `k` (copies of the slices, one per UAV). Blocks only while the
    /// queue is full.
    pub fn record(
        &mut self,
        k: u64,
        states: &[UavState],
        tels: &[Telemetry],
        controls: &[Controls],
        alive: &[bool],
        last: bool,
    ) -> Result<()> {
        let b = &mut self.batch;
        b.steps.push((k, last));
        b.states.extend_from_slice(states);
        b.tels.extend_from_slice(tels);
        b.controls.extend_from_slice(controls);
        b.alive.extend_from_slice(alive);
        if b.steps.len() >= self.batch_steps || last {
            self.hand_over()?;
        }
        Ok(())
    }

    fn hand_over(&mut self) -> Result<()> {
        if self.batch.steps.is_empty() {
            return Ok(());
        }
        let mut next = self.free.try_recv().unwrap_or_default();
        next.clear();
        let full = std::mem::replace(&mut self.batch, next);
        let tx = self
            .tx
            .as_ref()
            .ok_or_else(|| anyhow!("trajectory writer already finished"))?;
        if tx.send(full).is_err() {
            // The writer stopped: its result says why.
            return Err(self
                .join()
                .err()
                .unwrap_or_else(|| anyhow!("trajectory writer stopped")));
        }
        Ok(())
    }

    /// Hands over what is left, waits until every row is written; returns the record's report.
    pub fn finish(mut self) -> Result<TrajectoryReport> {
        self.hand_over()?;
        self.join()
    }

    fn join(&mut self) -> Result<TrajectoryReport> {
        self.tx = None;
        let writer = self
            .writer
            .take()
            .ok_or_else(|| anyhow!("trajectory writer already finished"))?;
        writer
            .join()
            .map_err(|_| anyhow!("the trajectory writer thread panicked"))?
            .context("trajectory.csv")
    }
}

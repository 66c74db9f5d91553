//! The plant's trajectory recorder on a thread of its own, off the lockstep path.
//!
//! Formatting a row of `trajectory.csv` (~50 shortest-round-trip floats, ≈ 2.7 µs per UAV and
//! step when the caches are cold) costs five times the integration, and the plant is on the
//! critical path of every step. So the step loop only copies the step into a recycled buffer
//! and hands it over; a second thread formats, hashes and accumulates the metrics in the
//! same order as the in-process run (the content is identical, only the thread differs). It
//! keeps the default priority: at SCHED_IDLE it starved behind the spinning waiters, the
//! queue filled and the plant stalled (N = 100: 2.1 ms per step instead of 1.8). The queue is
//! bounded: if the writer falls that far behind, the plant waits for it.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use anyhow::{anyhow, Context, Result};
use common::control::Telemetry;
use common::model::{Controls, UavState};
use common::sim::{TrajectoryRecorder, TrajectoryReport};

/// One step's row of every UAV.
struct StepRow {
    k: u64,
    states: Vec<UavState>,
    tels: Vec<Telemetry>,
    controls: Vec<Controls>,
    alive: Vec<bool>,
    last: bool,
}

/// Budget of the queued rows: a few hundred steps at N = 100, a few dozen at N = 1000.
const QUEUE_BYTES: usize = 32 << 20;

/// [`TrajectoryRecorder`] behind a bounded queue and a writer thread.
pub struct BackgroundRecorder {
    tx: Option<SyncSender<StepRow>>,
    /// Buffers the writer is done with, for reuse (no allocation per step once warm).
    free: Receiver<StepRow>,
    writer: Option<JoinHandle<std::io::Result<TrajectoryReport>>>,
    n: usize,
}

impl BackgroundRecorder {
    /// Starts the writer thread for `n` UAVs.
    pub fn start(mut rec: TrajectoryRecorder, n: usize) -> Result<Self> {
        let row_bytes = n * (size_of::<UavState>() + size_of::<Telemetry>() + size_of::<Controls>() + 1);
        let depth = (QUEUE_BYTES / row_bytes.max(1)).clamp(4, 1024);
        let (tx, rx) = sync_channel::<StepRow>(depth);
        let (free_tx, free) = sync_channel::<StepRow>(depth + 2);
        let writer = std::thread::Builder::new()
            .name("trajectory".into())
            .spawn(move || {
                for row in rx {
                    rec.record(row.k, &row.states, &row.tels, &row.controls, &row.alive, row.last)?;
                    // The plant may have stopped taking buffers back; then this one is dropped.
                    let _ = free_tx.try_send(row);
                }
                rec.finish()
            })
            .context("starting the trajectory writer thread")?;
        Ok(Self {
            tx: Some(tx),
            free,
            writer: Some(writer),
            n,
        })
    }

    /// Queues the row of step `k` (copies of the slices). Blocks only while the queue is full.
    pub fn record(
        &mut self,
        k: u64,
        states: &[UavState],
        tels: &[Telemetry],
        controls: &[Controls],
        alive: &[bool],
        last: bool,
    ) -> Result<()> {
        let mut row = self.free.try_recv().unwrap_or_else(|_| StepRow {
            k,
            states: Vec::with_capacity(self.n),
            tels: Vec::with_capacity(self.n),
            controls: Vec::with_capacity(self.n),
            alive: Vec::with_capacity(self.n),
            last,
        });
        row.k = k;
        row.last = last;
        fill(&mut row.states, states);
        fill(&mut row.tels, tels);
        fill(&mut row.controls, controls);
        fill(&mut row.alive, alive);
        let tx = self
            .tx
            .as_ref()
            .ok_or_else(|| anyhow!("trajectory writer already finished"))?;
        if tx.send(row).is_err() {
            // The writer stopped: its result says why.
            return Err(self
                .join()
                .err()
                .unwrap_or_else(|| anyhow!("trajectory writer stopped")));
        }
        Ok(())
    }

    /// Waits until every queued row is written; returns the record's report.
    pub fn finish(mut self) -> Result<TrajectoryReport> {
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

fn fill<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
    dst.clear();
    dst.extend_from_slice(src);
}

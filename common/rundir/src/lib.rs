//! # dstc-rundir — the run directory
//!
//! What a run leaves on disk and how it is read back: `trajectory.csv`, `triggers.csv`, the
//! per-process reports and `summary.json` (typed, serde).

pub mod output;
mod record;
pub mod report;

pub use record::{compose_summary, reduction, summarize, Recorder, RunFiles, TrajectoryRecorder, TrajectoryReport};

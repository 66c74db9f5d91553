//! # dstc-protocol — the lockstep protocol of a swarm run
//!
//! The wire messages ([`msg`]) every process exchanges, the plant's suspicion window, and the
//! in-process run ([`inproc`]), which takes the steps in the order the processes take them.
//! Nothing here does I/O or reads a clock on its own.

pub mod agent;
pub mod inproc;
pub mod msg;
mod suspicion;

pub use agent::{AgentHost, AgentOutput, AgentReport, Released};
pub use inproc::{run_in_process, run_with_faults};
pub use suspicion::Suspicion;

//! # dstc-protocol — the lockstep protocol of a swarm run
//!
//! The wire messages ([`msg`]) every process exchanges and the roles of a run as state machines
//! with no I/O and no clock: the coordinator ([`coordinator`]: the authority of time), the
//! agent host ([`agent`]: one or K agents) and the plant ([`plant`]). Drivers move their
//! messages: the iceoryx2 drivers are the `swarm-coordinator`, `swarm-agent` and
//! `swarm-plant` binaries; [`inproc`] drives every role in one loop (the reference run), its
//! only clock read being the loop's wall time. A driver is generic over the work of its role
//! ([`AgentWork`], [`PlantWork`]): the real role, or the IPC floor's [`null`] role, which sends
//! the same messages and does nothing else.

pub mod agent;
pub mod coordinator;
pub mod inproc;
pub mod msg;
pub mod null;
pub mod plant;
mod roster;
mod suspicion;

pub use agent::{AgentHost, AgentOutput, AgentReport, AgentWork, Released};
pub use coordinator::{CoordinatorOutput, CoordinatorRole, CoordinatorTally, StatesSeen};
pub use inproc::{run_in_process, run_with_faults};
pub use null::{NullAgents, NullPlant};
pub use plant::{PlantOutput, PlantRole, PlantTally, PlantWork, Row, StepEnd};
pub use roster::StepRoster;
pub use suspicion::Suspicion;

//! # dstc-ipc — the iceoryx2 drivers of the protocol's roles
//!
//! Each module runs one role of `dstc-protocol` in a process of its own on one machine: it
//! opens the role's iceoryx2 ports (`dstc-transport`), decodes what arrives and hands it to the
//! role, encodes what the role sends, and waits with bounded deadlines. The binaries
//! `swarm-coordinator`, `swarm-plant` and `swarm-agent` are these drivers behind their
//! command lines.

pub mod agent;
pub mod coordinator;
pub mod plant;

//! The small subcommands of `swarm`, each with its arguments: `report` and `scenario`. (`run`,
//! `compare`, `bench`, `list` and `logs` own theirs in their modules.)

pub mod report;
pub mod scenario;

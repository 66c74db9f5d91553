//! `swarm-coordinator` started by hand (see tests/shared/bin_cli.rs).

const BIN: &str = env!("CARGO_BIN_EXE_swarm-coordinator");
const EXTRA: &[&str] = &[];

include!("../../tests/shared/bin_cli.rs");

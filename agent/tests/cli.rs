//! `swarm-agent` started by hand (see tests/shared/bin_cli.rs).

const BIN: &str = env!("CARGO_BIN_EXE_swarm-agent");
const EXTRA: &[&str] = &["--id", "1"];

include!("../../tests/shared/bin_cli.rs");

//! `swarm compare`. PLACEHOLDER: being written.

use std::path::PathBuf;

use clap::Args;

use crate::Failure;

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Scenario TOML file overriding any subset of the paper scenario.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Output directory (must not exist, or be empty).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub fn run(a: &CompareArgs) -> Result<(), Failure> {
    let _ = a;
    Err(Failure::Run("compare: not built yet".into()))
}

//! `swarm bench`. PLACEHOLDER: being written.

use clap::Args;

use crate::Failure;

#[derive(Debug, Args)]
pub struct BenchArgs {}

pub fn run(a: &BenchArgs) -> Result<(), Failure> {
    let _ = a;
    Err(Failure::Run("bench: not built yet".into()))
}

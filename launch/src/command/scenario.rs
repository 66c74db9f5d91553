//! `swarm scenario`: scenario files.

use clap::Subcommand;

use crate::Failure;

#[derive(Debug, Subcommand)]
pub enum ScenarioAction {
    /// Print the full default scenario as commented TOML.
    Print,
}

pub fn run(action: &ScenarioAction) -> Result<(), Failure> {
    match action {
        ScenarioAction::Print => print!("{}", dstc_core::scenario::commented_toml()),
    }
    Ok(())
}

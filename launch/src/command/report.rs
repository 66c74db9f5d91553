//! `swarm report`: the figures of one run directory.

use std::path::PathBuf;

use clap::Args;

use crate::Failure;

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A run directory written by `swarm run`.
    pub run_dir: PathBuf,
    /// Where to write the figures (default: RUN_DIR/figures/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub fn run(a: &ReportArgs) -> Result<(), Failure> {
    crate::figures::report_command(&a.run_dir, a.out.as_deref())
}

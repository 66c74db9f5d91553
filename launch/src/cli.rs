use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use dstc_core::scenario::TopologyKind;
use dstc_core::trigger::{MechanismName, Registry};

/// Fly a swarm of 6-DOF fixed-wing UAVs under prescribed-time fuzzy formation control with a
/// dynamic self-triggered communication mechanism, and count the messages it really sends.
#[derive(Debug, Parser)]
#[command(name = "swarm", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario (the paper scenario by default) and write a run directory.
    Run(RunArgs),
    /// Run every mechanism across processes and regenerate the paper's Tables 2–3 and Figures 4–10
    /// (report.md, tables.json, figures/).
    Compare(crate::compare::CompareArgs),
    /// Render the figures of one run directory from its CSV files.
    Report(ReportArgs),
    /// Measure µs per step in-process, across processes and on the bare IPC floor, side by side.
    Bench(crate::bench::BenchArgs),
    /// List the run, compare and bench directories under a folder (default runs/), oldest first.
    List(crate::runs::ListArgs),
    /// Show the per-process logs of a multi-process run, merged in time order.
    Logs(crate::runs::LogsArgs),
    /// Scenario files.
    Scenario {
        #[command(subcommand)]
        action: ScenarioAction,
    },
}

#[derive(Debug, Subcommand)]
pub enum ScenarioAction {
    /// Print the full default scenario as commented TOML.
    Print,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Pace the multi-process run at this multiple of real time (default: as fast as possible).
    #[arg(long, value_name = "FACTOR", default_value_t = 0.0, allow_negative_numbers = true)]
    pub realtime: f64,
    /// Where the processes run: auto (chosen by N and the CPUs), none, one-core, spread.
    #[arg(long, value_name = "P", default_value = "auto")]
    pub placement: PlacementArg,
    /// How processes wait for each other: auto, block, or spin (poll with sched_yield for
    /// --spin-us, then block).
    #[arg(long, value_name = "W", default_value = "auto")]
    pub wait: WaitArg,
    /// Poll budget of a spinning wait in µs (default: chosen by N and the CPUs, see
    /// docs/BENCHMARKS.md). Needs --wait spin or auto.
    #[arg(long, value_name = "US", allow_negative_numbers = true)]
    pub spin_us: Option<u64>,
    /// When the plant of a multi-process run formats trajectory.csv: auto (deferred from 25 UAVs
    /// per CPU), inline (each row during the loop), or deferred (rows spooled raw, formatted
    /// after the last step). The in-process run always writes inline.
    #[arg(long, value_name = "W", default_value = "auto")]
    pub trajectory_writes: TrajectoryWritesArg,
    /// Kill agent ID (SIGKILL) when the run reaches T seconds; repeatable. In-process: the same
    /// fault simulated at the same step.
    #[arg(long, value_name = "ID@T")]
    pub kill: Vec<String>,
    /// Agent controllers per agent process: a number, or auto (1 up to 128 UAVs, then about
    /// 2 processes per CPU). Each hosted agent keeps its own iceoryx2 node and ports.
    #[arg(long, value_name = "K", default_value = "auto")]
    pub agents_per_process: String,
    /// Start a killed agent again at T seconds: a new process takes the UAV back from the
    /// plant's current state, its transforms re-initialised with T as their origin; repeatable.
    #[arg(long, value_name = "ID@T")]
    pub restart: Vec<String>,
    /// Lose each broadcast value at its sender with probability P (seeded by --seed).
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub drop: Option<f64>,
    /// Delivery delay of broadcasts in steps (default 1; 0 only in-process).
    #[arg(long, value_name = "STEPS", allow_negative_numbers = true)]
    pub delay: Option<u64>,
    /// Run everything in this one process (the reference run).
    #[arg(long)]
    pub in_process: bool,
    /// Scenario TOML file overriding any subset of the paper scenario.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    // Its help lists the registered mechanisms.
    #[arg(long, value_name = "M", help = mechanism_help())]
    pub mechanism: Option<MechanismName>,
    /// Number of UAVs.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub agents: Option<usize>,
    /// Graph: star, line, ring, complete, random.
    #[arg(long, value_name = "T")]
    pub topology: Option<TopologyKind>,
    /// Seed for random graphs and generated initial conditions.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Horizon in seconds.
    #[arg(long, value_name = "SECS", allow_negative_numbers = true)]
    pub t_end: Option<f64>,
    /// Output directory (must not exist, or be empty). Default: runs/<scenario>-<mechanism>-<timestamp>/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// No progress bar and no result line.
    #[arg(long)]
    pub quiet: bool,
    /// Deadline of every wait inside the step loop, in ms (default: 2000, or 20 paced steps if
    /// longer). Raise it on a heavily loaded machine.
    #[arg(long, value_name = "MS", allow_negative_numbers = true)]
    pub step_timeout_ms: Option<u64>,
    /// Render the run's figures into <run dir>/figures/ at the end (as `swarm report`).
    #[arg(long)]
    pub plots: bool,
}

/// `--mechanism`'s help: the names in the registry.
fn mechanism_help() -> String {
    let names: Vec<&str> = Registry::builtin().names().collect();
    format!("Communication mechanism: {}", names.join(", "))
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A run directory written by `swarm run`.
    pub run_dir: PathBuf,
    /// Where to write the figures (default: RUN_DIR/figures/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PlacementArg {
    Auto,
    None,
    OneCore,
    Spread,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TrajectoryWritesArg {
    Auto,
    Inline,
    Deferred,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum WaitArg {
    Auto,
    Block,
    Spin,
}

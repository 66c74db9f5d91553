//! A multi-process run without processes: the coordinator, the plant and every agent driver of
//! `dstc-ipc` each on a thread of the test process, each with its own iceoryx2 node, talking
//! through iceoryx2 exactly as the processes of `swarm run` do. A run so started can fly a
//! mechanism registered by the test (`dstc_ipc::*::run_with` take the registry), which the
//! binaries cannot know.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use clap::Parser;
use dstc_core::scenario::Scenario;
use dstc_core::trigger::Registry;
use dstc_ipc::agent::AgentArgs;
use dstc_ipc::coordinator::CoordinatorArgs;
use dstc_ipc::plant::PlantArgs;

use crate::iox2_service_records_of_run;

/// A run id no other run of this machine has: `thr-<pid>-<tag>-<n>`.
pub fn unique_run_id(tag: &str) -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    format!(
        "thr-{}-{tag}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// Removes what the nodes of a run left in iceoryx2's directories when it is dropped (after
/// a failure, the threads' nodes may be gone without their cleanup).
pub struct RunIds {
    pub run_id: String,
}

impl Drop for RunIds {
    fn drop(&mut self) {
        let _ = dstc_transport::cleanup_run(&self.run_id);
        dstc_transport::sweep_service_records_of(&self.run_id);
    }
}

/// One run in threads: `scenario` (resolved against `registry` by every role) with run id
/// `run_id`, writing the run directory `dir` — the coordinator's `triggers.csv` and
/// `coordinator.json`, the plant's `trajectory.csv` and `plant.json`, every agent's
/// `agent-<id>.json`.
pub struct ThreadRun<'a> {
    pub scenario: &'a Scenario,
    pub registry: Arc<Registry>,
    pub dir: &'a Path,
    pub run_id: &'a str,
    /// How long the whole run may take before the threads are given up on.
    pub deadline: Duration,
}

type Role = (String, JoinHandle<anyhow::Result<()>>);

impl ThreadRun<'_> {
    /// Starts every role on its own thread and waits (at most `deadline`) for all of them;
    /// then checks no node of the run is alive and no service record of it is left. An error
    /// names every role that failed, panicked or did not end in time.
    pub fn run(&self) -> Result<(), String> {
        let _cleanup = RunIds {
            run_id: self.run_id.to_string(),
        };
        std::fs::create_dir_all(self.dir).map_err(|e| format!("{}: {e}", self.dir.display()))?;
        let scenario = self.dir.join("scenario.toml");
        let text = self.scenario.to_toml().map_err(|e| e.to_string())?;
        std::fs::write(&scenario, text).map_err(|e| format!("{}: {e}", scenario.display()))?;
        let roles = self.spawn(&scenario)?;
        join_all(roles, Instant::now() + self.deadline)?;
        let live = dstc_transport::live_nodes(self.run_id).map_err(|e| e.to_string())?;
        if !live.is_empty() {
            return Err(format!(
                "nodes of run {} still alive after every role ended: {live:?}",
                self.run_id
            ));
        }
        let records = iox2_service_records_of_run(self.run_id);
        if !records.is_empty() {
            return Err(format!("service records of run {} left: {records:?}", self.run_id));
        }
        Ok(())
    }

    /// The command line every role shares.
    fn node_args(&self, scenario: &Path) -> Vec<String> {
        let dir: PathBuf = self.dir.to_path_buf();
        [
            "--run-id",
            self.run_id,
            "--scenario",
            &scenario.to_string_lossy(),
            "--dir",
            &dir.to_string_lossy(),
            // Threads of a loaded test machine: the default 2 s is the processes'.
            "--step-timeout-ms",
            "10000",
        ]
        .map(str::to_string)
        .to_vec()
    }

    fn spawn(&self, scenario: &Path) -> Result<Vec<Role>, String> {
        let common = self.node_args(scenario);
        let with = |bin: &str, extra: &[String]| -> Vec<String> {
            std::iter::once(bin.to_string())
                .chain(common.iter().cloned())
                .chain(extra.iter().cloned())
                .collect()
        };
        let c = CoordinatorArgs::try_parse_from(with("swarm-coordinator", &[])).map_err(|e| e.to_string())?;
        let p = PlantArgs::try_parse_from(with("swarm-plant", &[])).map_err(|e| e.to_string())?;
        let mut roles = vec![
            spawn_role("coordinator", &self.registry, move |reg| {
                dstc_ipc::coordinator::run_with(&c, reg)
            })?,
            spawn_role("plant", &self.registry, move |reg| dstc_ipc::plant::run_with(&p, reg))?,
        ];
        for id in 1..=self.scenario.agents {
            let a = AgentArgs::try_parse_from(with("swarm-agent", &["--id".into(), id.to_string()]))
                .map_err(|e| e.to_string())?;
            roles.push(spawn_role(&format!("agent-{id}"), &self.registry, move |reg| {
                dstc_ipc::agent::run_with(&a, reg)
            })?);
        }
        Ok(roles)
    }
}

/// Starts the driver `run` on a thread named `name`.
fn spawn_role(
    name: &str,
    registry: &Arc<Registry>,
    run: impl FnOnce(&Registry) -> anyhow::Result<()> + Send + 'static,
) -> Result<Role, String> {
    let registry = Arc::clone(registry);
    std::thread::Builder::new()
        .name(name.to_string())
        .spawn(move || run(&registry))
        .map(|h| (name.to_string(), h))
        .map_err(|e| format!("spawning {name}: {e}"))
}

/// Joins every role, waiting until `deadline` at most (a thread not done by then is left
/// running, and named in the error).
fn join_all(mut roles: Vec<Role>, deadline: Instant) -> Result<(), String> {
    let mut failed = Vec::new();
    while !roles.is_empty() {
        let (done, running): (Vec<Role>, Vec<Role>) = roles.into_iter().partition(|(_, h)| h.is_finished());
        roles = running;
        for (name, h) in done {
            match h.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => failed.push(format!("{name}: {e:#}")),
                Err(_) => failed.push(format!("{name}: panicked")),
            }
        }
        if Instant::now() >= deadline {
            let left: Vec<&str> = roles.iter().map(|(n, _)| n.as_str()).collect();
            failed.push(format!("not done in time: {left:?}"));
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(failed.join("; "))
    }
}

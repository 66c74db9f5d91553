//! Node inspection for one run: who is alive, who died, and removing what the dead left.
//!
//! `Node::list` scans every node of the machine (~1 ms with 12 nodes, ~8.5 ms with 100), and
//! removing a dead node's resources takes 6–21 ms: call these after a missed deadline or at
//! the end of a run, never every step.

use std::time::Duration;

use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::{ipc, CallbackProgression, Node};

use super::config::validate_run_id;
use super::error::TransportError;
use super::ipc::iox_config;
use super::logging::init_logging;

/// How long [`cleanup_run`] waits for another process that is cleaning the same dead node.
const CLEANUP_WAIT: Duration = Duration::from_millis(500);

#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    ListAlive,
    RemoveDeadTry,
    RemoveDeadBlocking,
}

fn scan(run_id: &str, mode: Mode) -> Result<Vec<String>, TransportError> {
    validate_run_id(run_id)?;
    init_logging();
    let prefix = format!("{run_id}/");
    let mut names = Vec::new();
    let of_run = |name: Option<&str>| name.filter(|n| n.starts_with(&prefix)).map(str::to_owned);
    Node::<ipc::Service>::list(iox_config(), |state| {
        match state {
            NodeState::Alive(view) if mode == Mode::ListAlive => {
                if let Some(n) = of_run(view.details().as_ref().map(|d| d.name().as_str())) {
                    names.push(n);
                }
            }
            NodeState::Dead(view) if mode != Mode::ListAlive => {
                if let Some(n) = of_run(view.details().as_ref().map(|d| d.name().as_str())) {
                    let result = if mode == Mode::RemoveDeadTry {
                        view.try_remove_stale_resources()
                    } else {
                        view.blocking_remove_stale_resources(CLEANUP_WAIT)
                    };
                    match result {
                        Ok(()) => tracing::info!(node = %n, "removed stale resources of dead node"),
                        Err(e) => {
                            tracing::warn!(node = %n, "could not remove dead node's resources: {e:?}")
                        }
                    }
                    names.push(n);
                }
            }
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| TransportError::NodeList {
        run_id: run_id.to_string(),
        detail: format!("{e:?}"),
    })?;
    names.sort();
    Ok(names)
}

/// Names (`<run-id>/agent-7`) of the nodes of `run_id` whose process died without cleaning
/// up; their stale resources are removed on the way (without blocking: a node another process
/// is already cleaning is still reported).
pub fn dead_nodes(run_id: &str) -> Result<Vec<String>, TransportError> {
    scan(run_id, Mode::RemoveDeadTry)
}

/// Removes the resources of every dead node of `run_id` (waiting up to 0.5 s per node for
/// another process that is cleaning it) and returns how many dead nodes were found. For the
/// launcher after a run or after killing children — reap them first: an unreaped zombie still
/// holds its lock and is not seen as dead.
pub fn cleanup_run(run_id: &str) -> Result<usize, TransportError> {
    scan(run_id, Mode::RemoveDeadBlocking).map(|v| v.len())
}

/// Names of the live nodes of `run_id`, sorted.
pub fn live_nodes(run_id: &str) -> Result<Vec<String>, TransportError> {
    scan(run_id, Mode::ListAlive)
}

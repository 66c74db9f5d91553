//! Helpers of the unit tests.

use std::path::PathBuf;

/// An empty scratch directory `swarm-<tag>-<pid>` in the temporary directory (emptied if a
/// previous run left it).
pub fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swarm-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

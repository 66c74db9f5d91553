//! Helpers for the end-to-end tests.
//!
//! The tests spawn the real release binaries (`swarm`, `swarm-agent`, `swarm-plant`,
//! `swarm-coordinator`) found next to the test executable, and read the run directories they
//! write. Every spawned process is owned by a [`Proc`] guard that kills and reaps it (and the
//! processes it started) when dropped, so a failing test leaves nothing running; every wait has
//! a deadline. [`ThreadRun`] runs the binaries' drivers (`dstc-ipc`) on threads of the test
//! process instead, for what a binary cannot do (fly a mechanism the test registers).

mod files;
mod iox2;
mod procs;
mod run;
mod threads;

pub use files::*;
pub use iox2::*;
pub use procs::*;
pub use run::*;
pub use threads::*;

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The four binaries of the workspace the tests drive.
pub const BINARIES: [&str; 4] = ["swarm", "swarm-agent", "swarm-plant", "swarm-coordinator"];

/// The longest any single run may take before the test kills it and fails.
pub const RUN_DEADLINE: Duration = Duration::from_secs(300);

/// The four triggered channels of every UAV.
pub const CHANNELS: [&str; 4] = ["velocity", "roll", "pitch", "yaw"];

/// The directory holding the binaries: the test executable lives in `target/<profile>/deps/`,
/// the binaries in `target/<profile>/`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    exe.parent()
        .and_then(Path::parent)
        .unwrap_or_else(|| panic!("test executable {} has no grandparent directory", exe.display()))
        .to_path_buf()
}

/// Path of one workspace binary; panics with a clear message if it has not been built.
pub fn bin(name: &str) -> PathBuf {
    let p = bin_dir().join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        p.is_file(),
        "binary `{name}` not found at {} — run the tests with `cargo test --workspace` (it builds \
         them), or build them with the tests' profile (the end-to-end tests run the real \
         binaries from the same target directory)",
        p.display()
    );
    p
}

/// Panics unless all four binaries are present.
pub fn require_binaries() {
    for b in BINARIES {
        bin(b);
    }
}

/// A per-test scratch directory `temp_dir()/swarm-e2e-<tag>-<pid>`, emptied on creation.
/// Removed on drop when the test passed; kept (and its path printed) when it failed.
pub struct Scratch {
    pub path: PathBuf,
}

impl Scratch {
    pub fn new(tag: &str) -> Scratch {
        let path = std::env::temp_dir().join(format!("swarm-e2e-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&path);
        fs::create_dir_all(&path).unwrap_or_else(|e| panic!("create {}: {e}", path.display()));
        Scratch { path }
    }

    pub fn join(&self, p: &str) -> PathBuf {
        self.path.join(p)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("test failed: its files are kept in {}", self.path.display());
        } else {
            let _ = fs::remove_dir_all(&self.path);
        }
    }
}

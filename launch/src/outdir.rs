//! Run directories: written under a temporary name beside the target and renamed into place,
//! so a failed run leaves nothing half-written.

use std::path::{Path, PathBuf};

use crate::Failure;

/// A run directory being written.
pub struct Staged {
    pub tmp: PathBuf,
    pub target: PathBuf,
    done: bool,
}

/// Checks `target` (must not exist, or be an empty directory) and creates the staging directory.
pub fn stage(target: &Path) -> Result<Staged, Failure> {
    if target.exists() {
        let empty = std::fs::read_dir(target)
            .map(|mut d| d.next().is_none())
            .unwrap_or(false);
        if !target.is_dir() || !empty {
            return Err(Failure::Input(format!(
                "--out {}: exists and is not an empty directory",
                target.display()
            )));
        }
    }
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| {
        Failure::Input(format!(
            "--out {}: cannot create parent directory: {e}",
            target.display()
        ))
    })?;
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir(&tmp).map_err(|e| {
        Failure::Input(format!(
            "--out {}: cannot create {}: {e}",
            target.display(),
            tmp.display()
        ))
    })?;
    Ok(Staged {
        tmp,
        target: target.to_path_buf(),
        done: false,
    })
}

impl Staged {
    /// Moves the finished directory into place.
    pub fn commit(mut self) -> Result<PathBuf, Failure> {
        if self.target.exists() {
            std::fs::remove_dir(&self.target)
                .map_err(|e| Failure::Run(format!("cannot replace {}: {e}", self.target.display())))?;
        }
        std::fs::rename(&self.tmp, &self.target)
            .map_err(|e| Failure::Run(format!("cannot move run into {}: {e}", self.target.display())))?;
        self.done = true;
        Ok(self.target.clone())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// `runs/<scenario>-<mechanism>-<UTC timestamp>`.
pub fn default_dir(scenario: &str, mechanism: &str) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace([':', '-'], "")
        .replace('T', "-");
    PathBuf::from("runs").join(format!("{scenario}-{mechanism}-{}", stamp.trim_end_matches('Z')))
}

//! Figures of a run (and of a comparison of runs) rendered from the run directories' CSV files.
//! PLACEHOLDER: being written.

use std::path::{Path, PathBuf};

use crate::Failure;

/// Renders every single-run figure of `run_dir` into `out_dir` as PNG and SVG; returns the files.
pub fn render_run(run_dir: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, Failure> {
    let _ = (run_dir, out_dir);
    Err(Failure::Run("figures: not built yet".into()))
}

/// Renders the cross-mechanism figures (Fig. 10, messages) of `runs` = [(mechanism, run dir)].
pub fn render_compare(runs: &[(String, PathBuf)], out_dir: &Path) -> Result<Vec<PathBuf>, Failure> {
    let _ = (runs, out_dir);
    Err(Failure::Run("figures: not built yet".into()))
}

/// `swarm report RUN_DIR [--out DIR]`.
pub fn report_command(run_dir: &Path, out: Option<&Path>) -> Result<(), Failure> {
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| run_dir.join("figures"));
    render_run(run_dir, &out).map(|_| ())
}

//! The Lyapunov curves of Fig. 4b,c: the computable part of the paper's candidates
//! (`dstc_core::metrics::lyapunov`), summed over the live UAVs from the columns of
//! `trajectory.csv` when the run is loaded.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::colours;
use super::data::Run;
use super::decimate::Series;
use super::output::DrawResult;
use super::panel;
use super::style;

/// `fig4bc_lyapunov`: the two layers side by side, log scale.
pub fn fig4bc<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "Lyapunov functions, computable part (cf. Fig. 4b,c) — {}",
            style::run_tag(run)
        ),
    )?;
    let panels = body.split_evenly((1, 2));
    let l = &run.lyapunov;
    let layers: [(&str, &str, &Series, &str, &Series, &str); 2] = [
        (
            "(b) velocity layer, cf. L₂",
            "½Συ_V²  (barrier part of L₂)",
            &l.velocity,
            "½ΣE_V²  (shifted errors, m²/s²)",
            &l.velocity_shifted,
            "L₂ part (log)",
        ),
        (
            "(c) attitude layer, cf. L₄",
            "½Σ(|υ_φ|² + |e_ω|²)  (part of L₄)",
            &l.attitude,
            "½Σ(|E_φ|² + |e_ω|²)  (deg², deg²/s²)",
            &l.attitude_shifted,
            "L₄ part (log)",
        ),
    ];
    for (area, (caption, main_label, main, alt_label, alt, y_label)) in panels.iter().zip(layers) {
        let curves = [
            panel::Curve::new(main, colours::MAIN_RED, main_label).width(2),
            panel::Curve::new(alt, colours::DARK_BLUE, alt_label).dashed(),
        ];
        panel::log_panel(area, caption, y_label, &run.marks, style::t_range(run), &curves)?;
    }
    Ok(())
}

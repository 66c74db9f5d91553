//! `controls`: what the agents sent the plant — thrust and the three surface deflections.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::Run;
use super::output::DrawResult;
use super::style::{self, Curve};

const PANELS: [(&str, &str, &str); 4] = [
    ("Px", "(a) thrust Px", "Px (N)"),
    ("delta_a", "(b) aileron δa", "δa (deg)"),
    ("delta_e", "(c) elevator δe", "δe (deg)"),
    ("delta_r", "(d) rudder δr", "δr (deg)"),
];

pub fn controls<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "Control inputs: thrust and surface deflections — {}",
            style::run_tag(run)
        ),
    )?;
    let x = style::t_range(run);
    for (pos, (area, (col, caption, unit))) in body.split_evenly((2, 2)).iter().zip(PANELS).enumerate() {
        let lines: Vec<Curve> = run
            .uavs
            .iter()
            .enumerate()
            .map(|(k, u)| {
                let w = style::stacked_width(k, run.uavs.len()) - 1;
                Curve::new(u.s(col), style::uav_color(u.id), &format!("UAV {}", u.id)).width(w)
            })
            .collect();
        let bands = style::envelope(run, col);
        let y = style::with_band(
            style::y_range(lines.iter().map(|l| l.pts), &x),
            bands.first().map(|b| b.band),
            &x,
        );
        let legend = (pos == 0).then_some(SeriesLabelPosition::LowerRight);
        style::time_panel(area, caption, unit, &run.marks, x.clone(), y, &bands, &lines, legend)?;
    }
    Ok(())
}

//! Tracking figures: states against commands (Fig. 5), shifted errors in their self-adjusting
//! boundaries for every UAV (Fig. 6) and for UAV 2 with its raw errors (Fig. 7), and the barrier
//! coordinates υ.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::colours;
use super::data::{Marks, Run};
use super::output::DrawResult;
use super::panel::{self, Curve, Shade, TimePanel};
use super::style::{self, PAPER_ORDER};
use dstc_core::CHANNELS;

pub const STATE: [&str; 4] = ["V", "phi", "theta", "psi"];
pub const COMMAND: [&str; 4] = ["V_r", "phi_r", "theta_r", "psi_r"];
/// Axis titles of [`STATE`].
pub const STATE_UNIT: [&str; 4] = ["V (m/s)", "φ (deg)", "θ (deg)", "ψ (deg)"];

/// Every drawn UAV's curve of column `col` in its colour, labelled "UAV i": wider first, so
/// that coinciding curves all show, and `thinner` px thinner than the state curves.
pub fn uav_curves<'a>(run: &'a Run, col: &str, thinner: u32) -> Vec<Curve<'a>> {
    let n = run.uavs.len();
    run.uavs
        .iter()
        .enumerate()
        .map(|(k, u)| {
            let w = style::stacked_width(k, n).saturating_sub(thinner).max(1);
            Curve::new(u.s(col), colours::uav_color(u.id), &format!("UAV {}", u.id)).width(w)
        })
        .collect()
}

/// A 2×2 figure of one run: panel `pos` (paper order) shows `lines(pos)`, with the spread of
/// the column `band` over all UAVs, its legend in the first panel at `legend`.
pub fn run_panels<'a, DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &'a Run,
    title: &str,
    legend: SeriesLabelPosition,
    panel: impl Fn(usize) -> RunPanel<'a>,
) -> DrawResult {
    let body = style::title(root, &format!("{title} — {}", style::run_tag(run)))?;
    for (pos, area) in body.split_evenly((2, 2)).iter().enumerate() {
        let p = panel(pos);
        let bands = panel::envelope(run, &p.band);
        TimePanel {
            caption: &p.caption,
            y_label: p.y_label,
            marks: &run.marks,
            x: style::t_range(run),
            bands: &bands,
            lines: &p.lines,
            legend: (pos == 0).then(|| legend.clone()),
        }
        .draw(area)?;
    }
    Ok(())
}

/// What one panel of [`run_panels`] shows.
pub struct RunPanel<'a> {
    pub caption: String,
    pub y_label: &'a str,
    pub lines: Vec<Curve<'a>>,
    /// The column whose spread over all UAVs is shaded (when not all are drawn).
    pub band: String,
}

/// `fig5_attitude_speed`: roll, pitch, yaw (deg) and speed (m/s) of every UAV with the commands.
pub fn fig5<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let title = "Attitude and speed against their commands (cf. Fig. 5)";
    run_panels(root, run, title, SeriesLabelPosition::UpperRight, |pos| {
        let c = PAPER_ORDER[pos];
        let mut lines = Vec::new();
        for (k, line) in uav_curves(run, STATE[c], 0).into_iter().enumerate() {
            lines.push(line);
            let label = if k == 0 { "command" } else { "" };
            lines.push(Curve::new(run.uavs[k].s(COMMAND[c]), BLACK, label).dashed());
        }
        RunPanel {
            caption: style::channel_caption(pos, c),
            y_label: STATE_UNIT[c],
            lines,
            band: STATE[c].into(),
        }
    })
}

/// What the rows of a 4×2 error figure share.
pub struct Grid<'a> {
    pub title: String,
    pub marks: &'a Marks,
    pub x: Range<f64>,
    /// Start of the zoom of channel c (s): its prescribed time `T_f`.
    pub zoom_from: [f64; 4],
    pub y_name: &'a str,
}

/// Rows (a)–(d) of a 4×2 figure: the whole run on the left, the steady state from `T_f` on
/// the right, where the ±η∞ boundaries and the small residual errors are visible.
pub fn error_grid<'a, DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    g: &Grid,
    rows: impl Fn(usize) -> (Vec<Curve<'a>>, Vec<Shade<'a>>),
) -> DrawResult {
    let body = style::title(root, &g.title)?;
    let areas = body.split_evenly((4, 2));
    let x = g.x.clone();
    for (pos, &c) in PAPER_ORDER.iter().enumerate() {
        let (lines, bands) = rows(c);
        let y_label = format!("{} ({})", g.y_name, style::channel_unit(c));
        let caption = style::channel_caption(pos, c);
        let full = TimePanel {
            caption: &caption,
            y_label: &y_label,
            marks: g.marks,
            x: x.clone(),
            bands: &bands,
            lines: &lines,
            legend: (pos == 0).then_some(SeriesLabelPosition::LowerRight),
        };
        full.draw(&areas[2 * pos])?;
        let t0 = g.zoom_from[c].clamp(x.start, x.end);
        let zoom = format!("{caption}, zoom t ≥ {} s", style::secs(t0));
        TimePanel {
            caption: &zoom,
            x: t0..x.end.max(t0 + 1e-6),
            legend: None,
            ..full
        }
        .draw(&areas[2 * pos + 1])?;
    }
    Ok(())
}

/// The grid settings of one run.
fn grid<'a>(run: &'a Run, title: String, y_name: &'a str) -> Grid<'a> {
    Grid {
        title,
        marks: &run.marks,
        x: style::t_range(run),
        zoom_from: [0, 1, 2, 3].map(|c| run.t_f(c)),
        y_name,
    }
}

/// `fig6_transformed_errors`: E of every UAV inside its boundaries L, U (model.md §4.3, §5.1).
pub fn fig6<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let title = format!(
        "Transformed errors E with self-adjusting boundaries L, U (cf. Fig. 6) — {}",
        style::run_tag(run)
    );
    error_grid(root, &grid(run, title, "E"), |c| {
        let ch = CHANNELS[c];
        let mut lines = Vec::new();
        for (k, u) in run.uavs.iter().enumerate() {
            let first = k == 0;
            lines.push(Curve::new(
                u.s(&format!("U_{ch}")),
                colours::BOUND,
                if first { "U (upper)" } else { "" },
            ));
            lines.push(
                Curve::new(
                    u.s(&format!("L_{ch}")),
                    colours::BOUND,
                    if first { "L (lower)" } else { "" },
                )
                .dashed(),
            );
        }
        let n = run.uavs.len();
        for (k, u) in run.uavs.iter().enumerate() {
            // A legend of many UAVs would not fit a grid panel; colours are those of Fig. 5.
            let label = if n <= style::GRID_LEGEND_UAVS {
                format!("UAV {} E", u.id)
            } else {
                String::new()
            };
            lines.push(
                Curve::new(u.s(&format!("E_{ch}")), colours::uav_color(u.id), &label).width(style::stacked_width(k, n)),
            );
        }
        (lines, panel::envelope(run, &format!("E_{ch}")))
    })
}

/// `fig7_uav2_errors`: UAV 2's raw error e and transformed error E with its boundaries.
pub fn fig7<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let Some(u) = run.focus() else { return Ok(()) };
    let title = format!(
        "UAV {}: raw errors e and transformed errors E = e − h·S in L, U (cf. Fig. 7) — {}",
        u.id,
        style::run_tag(run)
    );
    error_grid(root, &grid(run, title, "error"), |c| {
        let ch = CHANNELS[c];
        let lines = vec![
            Curve::new(u.s(&format!("U_{ch}")), colours::DARK_BLUE, "U (upper boundary)"),
            Curve::new(u.s(&format!("L_{ch}")), colours::DARK_BLUE, "L (lower boundary)").dashed(),
            Curve::new(u.s(&format!("e_{ch}")), colours::GREEN, "e (raw error)").width(2),
            Curve::new(u.s(&format!("E_{ch}")), colours::MAIN_RED, "E (transformed error)").width(2),
        ];
        (lines, Vec::new())
    })
}

/// `upsilon_barrier`: υ = ln((E − L)/(U − E)) per channel (model.md §5.2) — 0 mid-envelope, ±∞ at a
/// boundary; the velocity υ is what the velocity layer broadcasts.
pub fn upsilon<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let title = "Barrier coordinates υ = ln((E − L)/(U − E)), model.md §5.2";
    run_panels(root, run, title, SeriesLabelPosition::UpperRight, |pos| {
        let c = PAPER_ORDER[pos];
        let col = format!("upsilon_{}", CHANNELS[c]);
        RunPanel {
            caption: style::channel_caption(pos, c),
            y_label: "υ (dimensionless)",
            lines: uav_curves(run, &col, 0),
            band: col,
        }
    })
}

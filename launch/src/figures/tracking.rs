//! Tracking figures: states against commands (Fig. 5), shifted errors in their self-adjusting
//! boundaries for every UAV (Fig. 6) and for UAV 2 with its raw errors (Fig. 7), and the barrier
//! coordinates υ.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{Marks, Run};
use super::output::DrawResult;
use super::style::{self, Curve, Shade, PAPER_ORDER};
use dstc_core::CHANNELS;

pub const STATE: [&str; 4] = ["V", "phi", "theta", "psi"];
pub const COMMAND: [&str; 4] = ["V_r", "phi_r", "theta_r", "psi_r"];

/// `fig5_attitude_speed`: roll, pitch, yaw (deg) and speed (m/s) of every UAV with the commands.
pub fn fig5<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "Attitude and speed against their commands (cf. Fig. 5) — {}",
            style::run_tag(run)
        ),
    )?;
    let x = style::t_range(run);
    for (pos, (area, &c)) in body.split_evenly((2, 2)).iter().zip(&PAPER_ORDER).enumerate() {
        let mut lines = Vec::new();
        let n = run.uavs.len();
        for (k, u) in run.uavs.iter().enumerate() {
            let label = format!("UAV {}", u.id);
            lines.push(Curve::new(u.s(STATE[c]), style::uav_color(u.id), &label).width(style::stacked_width(k, n)));
            let label = if k == 0 { "command" } else { "" };
            lines.push(Curve::new(u.s(COMMAND[c]), BLACK, label).dashed());
        }
        let bands = style::envelope(run, STATE[c]);
        let y = style::with_band(
            style::y_range(lines.iter().map(|l| l.pts), &x),
            bands.first().map(|b| b.band),
            &x,
        );
        let unit = if c == 0 {
            "V (m/s)"
        } else {
            ["", "φ (deg)", "θ (deg)", "ψ (deg)"][c]
        };
        let legend = (pos == 0).then_some(SeriesLabelPosition::UpperRight);
        style::time_panel(
            area,
            &style::channel_caption(pos, c),
            unit,
            &run.marks,
            x.clone(),
            y,
            &bands,
            &lines,
            legend,
        )?;
    }
    Ok(())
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
        let band = bands.first().map(|b| b.band);
        let y = style::with_band(style::y_range(lines.iter().map(|l| l.pts), &x), band, &x);
        let legend = (pos == 0).then_some(SeriesLabelPosition::LowerRight);
        style::time_panel(
            &areas[2 * pos],
            &caption,
            &y_label,
            g.marks,
            x.clone(),
            y,
            &bands,
            &lines,
            legend,
        )?;
        let t0 = g.zoom_from[c].clamp(x.start, x.end);
        let zx = t0..x.end.max(t0 + 1e-6);
        let zy = style::with_band(style::y_range(lines.iter().map(|l| l.pts), &zx), band, &zx);
        let zcap = format!("{caption}, zoom t ≥ {} s", style::secs(t0));
        style::time_panel(
            &areas[2 * pos + 1],
            &zcap,
            &y_label,
            g.marks,
            zx,
            zy,
            &bands,
            &lines,
            None,
        )?;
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
                style::BOUND,
                if first { "U (upper)" } else { "" },
            ));
            lines.push(
                Curve::new(
                    u.s(&format!("L_{ch}")),
                    style::BOUND,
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
                Curve::new(u.s(&format!("E_{ch}")), style::uav_color(u.id), &label).width(style::stacked_width(k, n)),
            );
        }
        (lines, style::envelope(run, &format!("E_{ch}")))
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
            Curve::new(u.s(&format!("U_{ch}")), style::DARK_BLUE, "U (upper boundary)"),
            Curve::new(u.s(&format!("L_{ch}")), style::DARK_BLUE, "L (lower boundary)").dashed(),
            Curve::new(u.s(&format!("e_{ch}")), style::GREEN, "e (raw error)").width(2),
            Curve::new(u.s(&format!("E_{ch}")), style::MAIN_RED, "E (transformed error)").width(2),
        ];
        (lines, Vec::new())
    })
}

/// `upsilon_barrier`: υ = ln((E − L)/(U − E)) per channel (model.md §5.2) — 0 mid-envelope, ±∞ at a
/// boundary; the velocity υ is what the velocity layer broadcasts.
pub fn upsilon<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "Barrier coordinates υ = ln((E − L)/(U − E)), model.md §5.2 — {}",
            style::run_tag(run)
        ),
    )?;
    let x = style::t_range(run);
    for (pos, (area, &c)) in body.split_evenly((2, 2)).iter().zip(&PAPER_ORDER).enumerate() {
        let col = format!("upsilon_{}", CHANNELS[c]);
        let n = run.uavs.len();
        let lines: Vec<Curve> = run
            .uavs
            .iter()
            .enumerate()
            .map(|(k, u)| {
                Curve::new(u.s(&col), style::uav_color(u.id), &format!("UAV {}", u.id))
                    .width(style::stacked_width(k, n))
            })
            .collect();
        let bands = style::envelope(run, &col);
        let y = style::with_band(
            style::y_range(lines.iter().map(|l| l.pts), &x),
            bands.first().map(|b| b.band),
            &x,
        );
        let legend = (pos == 0).then_some(SeriesLabelPosition::UpperRight);
        style::time_panel(
            area,
            &style::channel_caption(pos, c),
            "υ (dimensionless)",
            &run.marks,
            x.clone(),
            y,
            &bands,
            &lines,
            legend,
        )?;
    }
    Ok(())
}

//! `fig4d_trajectories_3d`: the flight paths (north, east, altitude) in 3-D, with a top view
//! and a side view beside it.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{Point3, Run};
use super::output::DrawResult;
use super::style;

/// Range of one coordinate over the drawn paths and every UAV's endpoints, padded (min 10 m).
fn range(run: &Run, f: impl Fn(&Point3) -> f64) -> Range<f64> {
    let vals = run
        .uavs
        .iter()
        .flat_map(|u| u.path.iter())
        .chain(run.endpoints.iter().flat_map(|(a, b)| [a, b]))
        .map(f)
        .filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
    if lo > hi {
        return 0.0..1.0;
    }
    let pad = (0.05 * (hi - lo)).max(10.0);
    lo - pad..hi + pad
}

pub fn fig4d<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let body = style::title(
        root,
        &format!("Flight paths, NED frame (cf. Fig. 4d) — {}", style::run_tag(run)),
    )?;
    let (left, right) = body.split_horizontally(body.dim_in_pixel().0 * 62 / 100);
    let (top, bottom) = right.split_vertically(right.dim_in_pixel().1 / 2);
    let (north, east, alt) = (range(run, |p| p.0), range(run, |p| p.1), range(run, |p| p.2));
    let many = run.endpoints.len() > run.uavs.len();

    let mut ch = ChartBuilder::on(&left)
        .caption(
            "3-D paths: N = north, E = east (m), altitude (m); ● start, ▲ end",
            style::font(17),
        )
        .margin(16)
        .margin_left(80)
        .build_cartesian_3d(north.clone(), alt.clone(), east.clone())?;
    ch.with_projection(|mut p| {
        p.yaw = 0.65;
        p.pitch = 0.35;
        p.scale = 0.85;
        p.into_matrix()
    });
    // Plotters has no 3-D axis titles: the tick labels carry the axis name.
    let (nf, af, ef) = (
        |v: &f64| format!("N {v:.0}"),
        |v: &f64| format!("{v:.0} m alt"),
        |v: &f64| format!("E {v:.0}"),
    );
    ch.configure_axes()
        .x_formatter(&nf)
        .y_formatter(&af)
        .z_formatter(&ef)
        .x_labels(4)
        .z_labels(4)
        .label_style(style::font(13))
        .light_grid_style(BLACK.mix(0.06))
        .max_light_lines(3)
        .draw()?;
    if many {
        ch.draw_series(
            run.endpoints
                .iter()
                .map(|(a, _)| Circle::new((a.0, a.2, a.1), 2, BLACK.mix(0.3).filled())),
        )?;
        ch.draw_series(
            run.endpoints
                .iter()
                .map(|(_, b)| Circle::new((b.0, b.2, b.1), 2, BLACK.mix(0.6).filled())),
        )?;
    }
    for u in &run.uavs {
        let color = style::uav_color(u.id);
        let pts = u.path.iter().map(|p| (p.0, p.2, p.1));
        ch.draw_series(LineSeries::new(pts, color.stroke_width(2)))?
            .label(format!("UAV {}", u.id))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], color.stroke_width(3)));
        if let (Some(a), Some(b)) = (u.path.first(), u.path.last()) {
            ch.draw_series([Circle::new((a.0, a.2, a.1), 5, color.filled())])?;
            ch.draw_series([TriangleMarker::new((b.0, b.2, b.1), 8, color.filled())])?;
        }
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(style::font(14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .draw()?;

    projection(
        &top,
        run,
        "top view",
        "north (m)",
        "east (m)",
        north.clone(),
        east,
        |p| (p.0, p.1),
    )?;
    projection(
        &bottom,
        run,
        "side view",
        "north (m)",
        "altitude (m)",
        north,
        alt,
        |p| (p.0, p.2),
    )?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn projection<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &Run,
    caption: &str,
    x_label: &str,
    y_label: &str,
    x: Range<f64>,
    y: Range<f64>,
    f: impl Fn(&Point3) -> (f64, f64) + Copy,
) -> DrawResult {
    let mut ch = style::chart(area, caption, x_label, y_label, x, y)?;
    if run.endpoints.len() > run.uavs.len() {
        ch.draw_series(
            run.endpoints
                .iter()
                .map(|(_, b)| Circle::new(f(b), 2, BLACK.mix(0.5).filled())),
        )?;
    }
    for u in &run.uavs {
        let color = style::uav_color(u.id);
        ch.draw_series(LineSeries::new(u.path.iter().map(f), color.stroke_width(2)))?;
        if let (Some(a), Some(b)) = (u.path.first(), u.path.last()) {
            ch.draw_series([Circle::new(f(a), 4, color.filled())])?;
            ch.draw_series([TriangleMarker::new(f(b), 7, color.filled())])?;
        }
    }
    Ok(())
}

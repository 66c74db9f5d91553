//! `fig4d_trajectories_3d`: the flight paths (north, east, altitude) in 3-D, with a top view
//! and a side view beside it.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::colours;
use super::data::{Point3, Run};
use super::output::DrawResult;
use super::panel;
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

/// One axis of a view: its title and range (m).
struct Axis<'a> {
    label: &'a str,
    range: Range<f64>,
}

pub fn fig4d<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let body = style::title(
        root,
        &format!("Flight paths, NED frame (cf. Fig. 4d) — {}", style::run_tag(run)),
    )?;
    let (left, right) = body.split_horizontally(body.dim_in_pixel().0 * 62 / 100);
    let (top, bottom) = right.split_vertically(right.dim_in_pixel().1 / 2);
    let (north, east, alt) = (range(run, |p| p.0), range(run, |p| p.1), range(run, |p| p.2));
    perspective(&left, run, [north.clone(), alt.clone(), east.clone()])?;
    let axis = |label, range| Axis { label, range };
    projection(
        &top,
        run,
        "top view",
        [axis("north (m)", north.clone()), axis("east (m)", east)],
        |p| (p.0, p.1),
    )?;
    projection(
        &bottom,
        run,
        "side view",
        [axis("north (m)", north), axis("altitude (m)", alt)],
        |p| (p.0, p.2),
    )?;
    Ok(())
}

/// The 3-D view over `[north, altitude, east]`, every UAV's start (●) and end (▲), the
/// undrawn UAVs' as small dots.
fn perspective<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &Run,
    [north, alt, east]: [Range<f64>; 3],
) -> DrawResult {
    let mut ch = ChartBuilder::on(area)
        .caption(
            "3-D paths: N = north, E = east (m), altitude (m); ● start, ▲ end",
            style::font(17),
        )
        .margin(16)
        .margin_left(80)
        .build_cartesian_3d(north, alt, east)?;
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
    // Plotted as (north, altitude, east).
    let at = |p: &Point3| (p.0, p.2, p.1);
    if run.endpoints.len() > run.uavs.len() {
        ch.draw_series(
            run.endpoints
                .iter()
                .map(|(a, _)| Circle::new(at(a), 2, BLACK.mix(0.3).filled())),
        )?;
        ch.draw_series(
            run.endpoints
                .iter()
                .map(|(_, b)| Circle::new(at(b), 2, BLACK.mix(0.6).filled())),
        )?;
    }
    for u in &run.uavs {
        let color = colours::uav_color(u.id);
        ch.draw_series(LineSeries::new(u.path.iter().map(at), color.stroke_width(2)))?
            .label(format!("UAV {}", u.id))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], color.stroke_width(3)));
        if let (Some(a), Some(b)) = (u.path.first(), u.path.last()) {
            ch.draw_series([Circle::new(at(a), 5, color.filled())])?;
            ch.draw_series([TriangleMarker::new(at(b), 8, color.filled())])?;
        }
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(style::font(14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .draw()?;
    Ok(())
}

/// A 2-D view of the paths over the axes `[x, y]`, a point projected by `f`.
fn projection<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &Run,
    caption: &str,
    [x, y]: [Axis; 2],
    f: impl Fn(&Point3) -> (f64, f64) + Copy,
) -> DrawResult {
    let mut ch = panel::chart(area, caption, x.label, y.label, x.range, y.range)?;
    if run.endpoints.len() > run.uavs.len() {
        ch.draw_series(
            run.endpoints
                .iter()
                .map(|(_, b)| Circle::new(f(b), 2, BLACK.mix(0.5).filled())),
        )?;
    }
    for u in &run.uavs {
        let color = colours::uav_color(u.id);
        ch.draw_series(LineSeries::new(u.path.iter().map(f), color.stroke_width(2)))?;
        if let (Some(a), Some(b)) = (u.path.first(), u.path.last()) {
            ch.draw_series([Circle::new(f(a), 4, color.filled())])?;
            ch.draw_series([TriangleMarker::new(f(b), 7, color.filled())])?;
        }
    }
    Ok(())
}

//! bench-steps.svg / .png: µs per step against N for every mode on log–log axes, with
//! each mode's least-squares line `µs = a + b·N` (and its R²) in the legend.

use std::ops::Range;
use std::path::Path;

use plotters::coord::combinators::{LogCoord, WithKeyPoints};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::report::Report;
use super::table::sig;
use super::Mode;
use crate::{Failure, ResultExt};

const SIZE: (u32, u32) = (860, 560);

/// Writes `bench-steps.svg` and `bench-steps.png` into `dir`.
pub fn render(rep: &Report, dir: &Path) -> Result<(), Failure> {
    crate::figures::register_fonts()?;
    let svg = dir.join("bench-steps.svg");
    let png = dir.join("bench-steps.png");
    {
        let area = SVGBackend::new(&svg, SIZE).into_drawing_area();
        draw(&area, rep).run_context(|| format!("plot {}", svg.display()))?;
    }
    let area = BitMapBackend::new(&png, SIZE).into_drawing_area();
    draw(&area, rep).run_context(|| format!("plot {}", png.display()))?;
    Ok(())
}

fn colour(mode: Mode) -> RGBColor {
    match mode {
        Mode::InProcess => RGBColor(31, 119, 180),
        Mode::MultiProcess => RGBColor(214, 39, 40),
        Mode::Floor => RGBColor(90, 90, 90),
        Mode::FloorSocket => RGBColor(160, 110, 40),
    }
}

/// Real time: one step per dt.
fn realtime_us(rep: &Report) -> f64 {
    rep.dt_s * 1e6
}

/// Every mode in the plot's order (the legend's and the drawing's: the lowest on top).
const MODES: [Mode; 4] = [Mode::FloorSocket, Mode::MultiProcess, Mode::Floor, Mode::InProcess];

/// The main rows' (N, µs per step) of `mode`, positive ones only (log axes).
fn points(rep: &Report, mode: Mode) -> Vec<(f64, f64)> {
    rep.main_rows()
        .filter(|r| r.mode == mode)
        .filter_map(|r| r.us_per_step.filter(|u| *u > 0.0).map(|u| (r.agents as f64, u)))
        .collect()
}

/// The axes: N around the measured sizes, µs around the points and real time.
fn ranges(rep: &Report, all: &[(f64, f64)]) -> (Range<f64>, Range<f64>) {
    let (xmin, xmax) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let rt = realtime_us(rep);
    let (ymin, ymax) = all.iter().fold((rt, rt), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (xmin, xmax) = if all.is_empty() { (1.0, 100.0) } else { (xmin, xmax) };
    (
        (xmin / 1.5).max(0.5)..(xmax * 1.5).max(xmin * 3.0),
        ymin / 3.0..ymax * 3.0,
    )
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<WithKeyPoints<LogCoord<f64>>, LogCoord<f64>>>;

fn draw<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, rep: &Report) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE)?;
    let all: Vec<(f64, f64)> = MODES.into_iter().flat_map(|m| points(rep, m)).collect();
    let (x_range, y_range) = ranges(rep, &all);
    // Ticks at the measured N only (a log axis would label 1, 2, 5, 10, …).
    let mut ticks: Vec<f64> = all.iter().map(|p| p.0).collect();
    ticks.sort_by(f64::total_cmp);
    ticks.dedup();
    // The repeat count without its explanation: the title has to fit the width.
    let repeat = rep.repeat.split(" (").next().unwrap_or(&rep.repeat);
    let title = format!(
        "µs per step against N — {} CPUs, {} s simulated, median of {repeat}{}",
        rep.machine.cpus,
        rep.t_end_s,
        rep.shape_text()
    );
    let title_px = if title.chars().count() > 72 { 17 } else { 20 };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", title_px))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range.clone().log_scale().with_key_points(ticks), y_range.log_scale())?;
    chart
        .configure_mesh()
        .x_desc("N (UAVs)")
        .y_desc("µs per step (log)")
        .label_style(("sans-serif", 14))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| if *y >= 1.0 { format!("{y:.0}") } else { format!("{y}") })
        .axis_desc_style(("sans-serif", 15))
        .draw()?;

    // Real time (dt): above this line the run is slower than the simulated clock.
    let rt = realtime_us(rep);
    chart
        .draw_series(DashedLineSeries::new(
            [(x_range.start, rt), (x_range.end, rt)],
            8,
            5,
            ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(2),
        ))?
        .label(format!("real time (dt = {} ms)", rep.dt_s * 1e3))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], RGBColor(120, 120, 120).stroke_width(2)));
    for mode in MODES {
        draw_mode(&mut chart, rep, mode)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    area.present()?;
    Ok(())
}

/// One mode's points, each with its value beside it, and its fit (in the legend).
fn draw_mode<DB: DrawingBackend>(chart: &mut Chart<DB>, rep: &Report, mode: Mode) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let p = points(rep, mode);
    if p.is_empty() {
        return Ok(());
    }
    let c = colour(mode);
    chart.draw_series(p.iter().map(|&xy| Circle::new(xy, 5, c.filled())))?;
    // Each point's value beside it, so the plot reads without the table.
    chart.draw_series(p.iter().map(|&(x, y)| {
        // Multi-process above-left of its point, the stock floor above-right, the others
        // below-right: the multi-process point lies close to the floor's at small N and to
        // the stock floor's at large N.
        let (pos, at) = match mode {
            Mode::MultiProcess => (Pos::new(HPos::Right, VPos::Bottom), (x / 1.03, y * 1.1)),
            Mode::FloorSocket => (Pos::new(HPos::Left, VPos::Bottom), (x * 1.03, y * 1.1)),
            _ => (Pos::new(HPos::Left, VPos::Top), (x * 1.03, y / 1.1)),
        };
        Text::new(sig(y), at, ("sans-serif", 13).into_font().color(&c).pos(pos))
    }))?;
    let fit = rep.fits.iter().find(|f| f.mode == mode);
    let label = match fit {
        Some(f) => format!(
            "{}: µs = {} + {}·N, R² = {:.3}",
            mode.label(),
            sig(f.fit.a),
            sig(f.fit.b),
            f.fit.r2
        ),
        None => mode.label().to_string(),
    };
    // The fit drawn as a curve on log–log axes, over the measured N only, and only where it
    // is at least half the smallest measured value: a line with a negative intercept would
    // otherwise plunge towards 0 on the log axis at small N.
    let (lo, hi) = (p.first().map_or(1.0, |q| q.0), p.last().map_or(1.0, |q| q.0));
    let shown_from = 0.5 * p.iter().map(|q| q.1).fold(f64::INFINITY, f64::min);
    let line: Vec<(f64, f64)> = match fit {
        Some(f) => (0..=60)
            .map(|i| lo * (hi / lo).powf(i as f64 / 60.0))
            .map(|x| (x, f.fit.at(x)))
            .filter(|q| q.1 > 0.0 && q.1 >= shown_from)
            .collect(),
        None => p.clone(),
    };
    chart
        .draw_series(LineSeries::new(line, c.stroke_width(2)))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(2)));
    Ok(())
}

//! Look of every figure: the bundled font, colours per UAV and per mechanism, panel layout,
//! and the overlays (disturbance windows, faults, divergence) shared by all time plots.

use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{Marks, Run};
use super::decimate::Band;
use super::output::{DrawError, DrawResult};
use crate::Failure;

/// DejaVu Sans (Bitstream Vera licence, `launch/assets/DejaVuSans-LICENSE.txt`), so text does
/// not depend on the fonts of the machine.
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
pub const FONT: &str = "sans-serif";

/// Size of a 2×2 or 1×2 figure (px).
pub const SIZE: (u32, u32) = (1200, 800);
/// Size of a 4×2 figure (full run | zoom on the steady state) (px).
pub const SIZE_GRID: (u32, u32) = (1400, 1150);

/// Registers the bundled font under every generic family plotters may ask for (once).
pub fn register_fonts() -> Result<(), Failure> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = DONE.get_or_init(|| {
        ["sans-serif", "serif", "monospace"]
            .iter()
            .all(|f| plotters::style::register_font(f, FontStyle::Normal, FONT_BYTES).is_ok())
    });
    if *ok {
        Ok(())
    } else {
        Err(Failure::run("figures: the bundled font could not be loaded"))
    }
}

/// Tableau-10: distinct, colour-blind-friendly enough, one per UAV (cycled beyond 10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
pub const MAIN_RED: RGBColor = RGBColor(214, 39, 40);
pub const DARK_BLUE: RGBColor = RGBColor(31, 70, 180);
pub const GREEN: RGBColor = RGBColor(30, 140, 30);
/// Boundaries L, U when several UAVs share a panel.
pub const BOUND: RGBColor = RGBColor(40, 40, 40);
pub const ORANGE: RGBColor = RGBColor(230, 120, 0);

/// Colour of UAV `id` (1-based) — the same in every figure.
pub fn uav_color(id: u32) -> RGBColor {
    PALETTE[(id.max(1) as usize - 1) % PALETTE.len()]
}

pub use super::colours::label_colors;

pub fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Draws the figure title and returns the area below it.
pub fn title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
) -> Result<DrawingArea<DB, Shift>, DrawError> {
    Ok(root.titled(text, font(24))?.margin(0, 4, 6, 10))
}

/// "dstcm · N = 3 · paper" for titles.
pub fn run_tag(run: &Run) -> String {
    let s = &run.summary;
    let mut t = format!("{} · N = {} · {}", s.mechanism, s.agents, s.scenario);
    if s.agents > run.uavs.len() {
        t.push_str(&format!(" ({} drawn, band = all)", run.uavs.len()));
    }
    t
}

/// Panel (a)–(d) order of the paper's figures: roll, pitch, yaw, speed (CSV channel indices).
pub const PAPER_ORDER: [usize; 4] = [1, 2, 3, 0];

/// "(a) roll φ", … for CSV channel `c` at paper position `pos`.
pub fn channel_caption(pos: usize, c: usize) -> String {
    let letter = ['a', 'b', 'c', 'd'][pos.min(3)];
    let name = ["speed V", "roll φ", "pitch θ", "yaw ψ"][c];
    format!("({letter}) {name}")
}

/// Unit of the errors of channel `c`.
pub fn channel_unit(c: usize) -> &'static str {
    if c == 0 {
        "m/s"
    } else {
        "deg"
    }
}

/// One curve of a panel.
#[derive(Clone)]
pub struct Curve<'a> {
    pub pts: &'a [(f64, f64)],
    pub color: RGBColor,
    pub label: Option<String>,
    pub width: u32,
    pub dashed: bool,
}

impl<'a> Curve<'a> {
    pub fn new(pts: &'a [(f64, f64)], color: RGBColor, label: &str) -> Self {
        Self {
            pts,
            color,
            label: (!label.is_empty()).then(|| label.to_string()),
            width: 1,
            dashed: false,
        }
    }
    pub fn width(mut self, w: u32) -> Self {
        self.width = w;
        self
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// The spread over all UAVs of column `col`, when a large swarm is drawn as a subset.
pub fn envelope<'a>(run: &'a Run, col: &str) -> Vec<Shade<'a>> {
    run.envelope
        .as_ref()
        .and_then(|e| e.get(col))
        .map(|b| Shade {
            band: b,
            label: "all UAVs (min–max)",
        })
        .into_iter()
        .collect()
}

/// Most UAVs labelled one by one in the legend of a small (4×2 grid) panel.
pub const GRID_LEGEND_UAVS: usize = 4;

/// Line width of the k-th of `n` UAVs drawn over each other: wider first, so that curves that
/// coincide (all E start mid-envelope, §5.1) still show every colour.
pub fn stacked_width(k: usize, n: usize) -> u32 {
    if n <= 4 {
        (1 + n - k).clamp(2, 4) as u32
    } else {
        2
    }
}

/// A shaded min/max band (the spread over all UAVs of a large swarm).
pub struct Shade<'a> {
    pub band: &'a Band,
    pub label: &'a str,
}

pub type Chart<'a, DB, Y> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>;

/// `[lo, hi]` of the values with `t` in `x`, padded by 6 %; a sensible range when flat or empty.
pub fn y_range<'a>(sets: impl IntoIterator<Item = &'a [(f64, f64)]>, x: &Range<f64>) -> Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in sets {
        for &(t, y) in s {
            if t >= x.start && t <= x.end && y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    pad(lo, hi)
}

/// Adds the band's values to a range.
pub fn with_band(r: Range<f64>, band: Option<&Band>, x: &Range<f64>) -> Range<f64> {
    let Some(b) = band else { return r };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(t, l, h) in b {
        if t >= x.start && t <= x.end {
            lo = lo.min(l);
            hi = hi.max(h);
        }
    }
    if lo > hi {
        return r;
    }
    let p = pad(lo, hi);
    r.start.min(p.start)..r.end.max(p.end)
}

fn pad(lo: f64, hi: f64) -> Range<f64> {
    if !(lo.is_finite() && hi.is_finite()) {
        return -1.0..1.0;
    }
    let span = hi - lo;
    if span <= 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        let d = (lo.abs() * 0.1).max(1e-9);
        return lo - d..hi + d;
    }
    lo - 0.06 * span..hi + 0.06 * span
}

/// Tick labels for an axis spanning `span`: as many decimals as the tick step needs, "0" for
/// a rounded zero (no "-0.0"), scientific notation for very large or very small values.
pub fn ticks(span: f64) -> impl Fn(&f64) -> String {
    let step = (span / 8.0).abs();
    let decimals = if step >= 1.0 || step == 0.0 {
        0
    } else {
        ((-step.log10()).ceil() as usize).min(6)
    };
    move |v: &f64| {
        let m = v.abs();
        if m != 0.0 && (m >= 1e6 || step < 1e-5) {
            return format!("{v:.2e}");
        }
        let s = format!("{v:.decimals$}");
        if s.parse::<f64>() == Ok(0.0) {
            "0".into()
        } else {
            s
        }
    }
}

/// A time for a caption: at most 3 decimals, no trailing zeros.
pub fn secs(t: f64) -> String {
    let s = format!("{t:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// Time axis of a run: 0 to its horizon (s).
pub fn t_range(run: &Run) -> Range<f64> {
    let end = run.summary.t_end.max(run.t_last);
    0.0..if end > 0.0 { end } else { 1.0 }
}

/// A linear chart with caption, axis titles and a light grid.
pub fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x_label: &str,
    y_label: &str,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, DB, RangedCoordf64>, DrawError> {
    let (xf, yf) = (ticks(x.end - x.start), ticks(y.end - y.start));
    let x_labels = (area.dim_in_pixel().0 / 90).clamp(3, 10) as usize;
    let mut c = ChartBuilder::on(area)
        .caption(caption, font(18))
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(72)
        .build_cartesian_2d(x, y)?;
    c.configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(font(14))
        .axis_desc_style(font(15))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .x_labels(x_labels)
        .y_labels(7)
        .draw()?;
    Ok(c)
}

/// Shades the disturbance windows and draws the fault and divergence lines over `y`.
pub fn overlay<'a, DB: DrawingBackend + 'a, Y: Ranged<ValueType = f64>>(
    c: &mut Chart<'a, DB, Y>,
    marks: &Marks,
    y: (f64, f64),
    legend: bool,
) -> DrawResult {
    let x = c.as_coord_spec().get_x_range();
    let visible = |a: f64, b: f64| b >= x.start && a <= x.end;
    for w in marks.windows.iter().filter(|w| visible(w.start, w.end)) {
        let s = c.draw_series(std::iter::once(Rectangle::new(
            [(w.start, y.0), (w.end, y.1)],
            ORANGE.mix(0.10).filled(),
        )))?;
        if legend {
            s.label(w.label.clone())
                .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], ORANGE.mix(0.25).filled()));
        }
    }
    for m in marks.markers.iter().filter(|m| visible(m.t, m.t)) {
        let color = if m.divergence { MAIN_RED } else { RGBColor(120, 0, 120) };
        let s = c.draw_series(DashedLineSeries::new(
            [(m.t, y.0), (m.t, y.1)],
            8,
            4,
            color.stroke_width(2),
        ))?;
        if legend {
            s.label(format!("{} (t = {:.2} s)", m.label, m.t))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    Ok(())
}

/// Draws the curves (and their legend entries).
pub fn curves<'a, DB: DrawingBackend + 'a, Y: Ranged<ValueType = f64>>(
    c: &mut Chart<'a, DB, Y>,
    curves: &[Curve],
    map_y: impl Fn(f64) -> f64 + Copy,
) -> DrawResult {
    // Points outside the time window would be drawn clamped onto the frame.
    let x = c.as_coord_spec().get_x_range();
    for cv in curves {
        let style = cv.color.stroke_width(cv.width);
        let (a, b) = (
            cv.pts.partition_point(|p| p.0 < x.start),
            cv.pts.partition_point(|p| p.0 <= x.end),
        );
        let pts: Vec<(f64, f64)> = cv.pts[a..b.max(a)].iter().map(|&(t, y)| (t, map_y(y))).collect();
        let pieces = if cv.width > 1 {
            let px: Vec<(i32, i32)> = pts.iter().map(|p| c.backend_coord(p)).collect();
            split_sharp(&px)
        } else {
            std::iter::once(0..pts.len()).collect()
        };
        // The legend entry hangs on the first piece, drawn last (an entry borrows the chart).
        let mut pieces = pieces.into_iter();
        let first = pieces.next().unwrap_or(0..0);
        for r in pieces {
            let piece = pts[r].iter().copied();
            if cv.dashed {
                c.draw_series(DashedLineSeries::new(piece, 7, 4, style))?;
            } else {
                c.draw_series(LineSeries::new(piece, style))?;
            }
        }
        let piece = pts[first].iter().copied();
        let anno = if cv.dashed {
            c.draw_series(DashedLineSeries::new(piece, 7, 4, style))?
        } else {
            c.draw_series(LineSeries::new(piece, style))?
        };
        let Some(l) = &cv.label else { continue };
        let w = cv.width.max(2);
        let color = cv.color;
        let anno = anno.label(l.clone());
        if cv.dashed {
            anno.legend(move |(x, y)| {
                plotters::element::DashedPathElement::new([(x, y), (x + 24, y)], 6, 3, color.stroke_width(w))
            });
        } else {
            anno.legend(move |(x, y)| PathElement::new([(x, y), (x + 22, y)], color.stroke_width(w)));
        }
    }
    Ok(())
}

/// Index ranges of a pixel path split at every turn sharper than 90°. The bitmap backend
/// outlines a thick line as a polygon, and the inner corner of a one-step spike (a near
/// reversal) lands far outside the panel; pieces without such corners draw correctly.
pub fn split_sharp(px: &[(i32, i32)]) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    // Last two distinct pixels of the current piece.
    let mut prev: Option<(i32, i32)> = None;
    let mut last: Option<(i32, i32)> = None;
    for (i, &p) in px.iter().enumerate() {
        if last == Some(p) {
            continue;
        }
        if let (Some(a), Some(b)) = (prev, last) {
            let (u, v) = ((b.0 - a.0, b.1 - a.1), (p.0 - b.0, p.1 - b.1));
            if i64::from(u.0) * i64::from(v.0) + i64::from(u.1) * i64::from(v.1) < 0 {
                // The new piece starts at the corner point b (index i − 1 or earlier).
                let corner = px[..i].iter().rposition(|&q| q == b).unwrap_or(i - 1);
                out.push(start..corner + 1);
                start = corner;
            }
        }
        prev = last;
        last = Some(p);
    }
    if start < px.len() {
        out.push(start..px.len());
    }
    out
}

/// Fills the bands behind the curves.
pub fn shades<'a, DB: DrawingBackend + 'a>(c: &mut Chart<'a, DB, RangedCoordf64>, shades: &[Shade]) -> DrawResult {
    for s in shades {
        if s.band.is_empty() {
            continue;
        }
        let mut poly: Vec<(f64, f64)> = s.band.iter().map(|p| (p.0, p.2)).collect();
        poly.extend(s.band.iter().rev().map(|p| (p.0, p.1)));
        c.draw_series(std::iter::once(Polygon::new(poly, BLACK.mix(0.13).filled())))?
            .label(s.label)
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], BLACK.mix(0.2).filled()));
    }
    Ok(())
}

/// The legend box, if anything is labelled.
pub fn legend<'a, DB: DrawingBackend + 'a, Y: Ranged<ValueType = f64>>(
    c: &mut Chart<'a, DB, Y>,
    pos: SeriesLabelPosition,
) -> DrawResult {
    c.configure_series_labels()
        .position(pos)
        .label_font(font(13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .margin(8)
        .draw()?;
    Ok(())
}

/// A linear time panel: overlays, bands, curves, legend.
#[allow(clippy::too_many_arguments)]
pub fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_label: &str,
    marks: &Marks,
    x: Range<f64>,
    y: Range<f64>,
    bands: &[Shade],
    lines: &[Curve],
    legend_pos: Option<SeriesLabelPosition>,
) -> DrawResult {
    let yy = (y.start, y.end);
    let mut c = chart(area, caption, "t (s)", y_label, x, y)?;
    overlay(&mut c, marks, yy, legend_pos.is_some())?;
    shades(&mut c, bands)?;
    curves(&mut c, lines, |v| v)?;
    if let Some(p) = legend_pos {
        legend(&mut c, p)?;
    }
    Ok(())
}

/// A log-scale time panel of positive curves; values below the floor (12 decades under the
/// peak) are drawn at the floor.
pub fn log_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_label: &str,
    marks: &Marks,
    x: Range<f64>,
    lines: &[Curve],
) -> DrawResult {
    let peak = lines
        .iter()
        .flat_map(|c| c.pts.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let low = lines
        .iter()
        .flat_map(|c| c.pts.iter().map(|p| p.1))
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold(f64::INFINITY, f64::min);
    let hi = if peak > 0.0 { peak * 3.0 } else { 1.0 };
    let lo = if low.is_finite() {
        low.max(hi * 1e-12)
    } else {
        hi * 1e-6
    };
    let floor = lo;
    let fmt = |v: &f64| format!("{v:.0e}");
    let xf = ticks(x.end - x.start);
    let mut c = ChartBuilder::on(area)
        .caption(caption, font(18))
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(72)
        .build_cartesian_2d(x, (lo..hi).log_scale())?;
    c.configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_label)
        .label_style(font(14))
        .axis_desc_style(font(15))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .y_label_formatter(&fmt)
        .x_label_formatter(&xf)
        .x_labels(8)
        .y_labels(8)
        .draw()?;
    overlay(&mut c, marks, (lo, hi), true)?;
    curves(&mut c, lines, move |v| if v.is_finite() { v.max(floor) } else { floor })?;
    legend(&mut c, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_split_sharp_cuts_spikes_only() {
        // A smooth path stays whole.
        let smooth = [(0, 0), (1, 0), (2, 1), (3, 1)];
        assert_eq!(split_sharp(&smooth), vec![0..4]);
        // A one-step spike (down and back up) is cut at its tip; repeated pixels are skipped.
        let spike = [(0, 10), (1, 10), (2, 10), (2, 90), (2, 90), (3, 10), (4, 10)];
        let r = split_sharp(&spike);
        assert_eq!(r, vec![0..5, 4..7]);
        // Pieces overlap at the corner so the path stays connected.
        assert_eq!(r[0].end - 1, r[1].start);
        assert!(split_sharp(&[]).is_empty());
    }

    #[test]
    fn figures_ticks_and_secs_read_well() {
        let f = ticks(1.1);
        assert_eq!(f(&-0.00000001), "0");
        assert_eq!(f(&0.4), "0.4");
        assert_eq!(ticks(30.0)(&10.0), "10");
        assert_eq!(ticks(0.06)(&0.01), "0.010");
        assert_eq!(secs(3.5999999999999996), "3.6");
        assert_eq!(secs(5.0), "5");
        assert_eq!(secs(0.0), "0");
    }

    #[test]
    fn figures_y_range_pads_and_handles_flat_and_empty() {
        let r = y_range([&[(0.0, 0.0), (1.0, 10.0)][..]], &(0.0..1.0));
        assert!(r.start < 0.0 && r.end > 10.0);
        let r = y_range([&[(0.0, 5.0), (1.0, 5.0)][..]], &(0.0..1.0));
        assert!(r.start < 5.0 && r.end > 5.0);
        assert_eq!(y_range([&[][..]], &(0.0..1.0)), -1.0..1.0);
        // Only the points inside the time window count.
        let r = y_range([&[(0.0, 100.0), (5.0, 1.0), (6.0, 2.0)][..]], &(4.0..10.0));
        assert!(r.end < 3.0);
    }
}

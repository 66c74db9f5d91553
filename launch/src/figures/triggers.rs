//! Communication figures from `triggers.csv`: broadcast instants of every UAV (Fig. 8), UAV 2's
//! triggered signals with the values sent and held, and the inter-event intervals (Fig. 9).

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::colours;
use super::data::{Marks, Run, Trace};
use super::decimate::{bucket_size, MinMax};
use super::output::DrawResult;
use super::panel::{self, Curve};
use super::style::{self, PAPER_ORDER};

/// Above this many events per series, markers and stems become a plain (decimated) line.
const MAX_MARKERS: usize = 400;

/// The signal each channel broadcasts (model.md §9.1) and its axis title.
pub const SIGNAL: [(&str, &str); 4] = [
    ("upsilon_velocity", "υ_V (dimensionless)"),
    ("e_omega_p", "e_p (deg/s)"),
    ("e_omega_q", "e_q (deg/s)"),
    ("e_omega_r", "e_r (deg/s)"),
];

/// `(t_k, t_k − t_{k−1})` for consecutive broadcasts (s).
pub fn intervals(events: &[(f64, f64)]) -> Vec<(f64, f64)> {
    events.windows(2).map(|w| (w[1].0, w[1].0 - w[0].0)).collect()
}

/// Event times thinned to one per `bin` seconds (what a raster can show anyway).
fn thin(events: &[(f64, f64)], bin: f64) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for &(t, _) in events {
        // Tolerance: times are k·Δt with rounding error.
        let keep = match out.last() {
            Some(&l) => t - l >= bin * (1.0 - 1e-9),
            None => true,
        };
        if keep {
            out.push(t);
        }
    }
    out
}

/// One raster row: its label, colour and broadcasts.
pub struct RasterRow<'a> {
    pub label: String,
    pub color: RGBColor,
    pub events: &'a [(f64, f64)],
}

/// A panel with one row of ticks per entry, top row first.
pub fn raster_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    marks: &Marks,
    x: Range<f64>,
    rows: &[RasterRow],
) -> DrawResult {
    let n = rows.len();
    let bin = (x.end - x.start) / 1500.0;
    // Row k (0-based) sits at y = n − k so the first row is on top.
    let fmt = |v: &f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 1.0 && i as usize <= n {
            rows[n - i as usize].label.clone()
        } else {
            String::new()
        }
    };
    let y = 0.4..n as f64 + 0.6;
    let xf = style::ticks(x.end - x.start);
    let mut ch = ChartBuilder::on(area)
        .caption(caption, style::font(18))
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(130)
        .build_cartesian_2d(x, y.clone())?;
    ch.configure_mesh()
        .x_desc("t (s)")
        .label_style(style::font(14))
        .axis_desc_style(style::font(15))
        .y_labels(n + 1)
        .y_label_formatter(&fmt)
        .x_label_formatter(&xf)
        .bold_line_style(BLACK.mix(0.10))
        .light_line_style(TRANSPARENT)
        .x_labels(8)
        .draw()?;
    panel::overlay(&mut ch, marks, (y.start, y.end), false)?;
    for (k, r) in rows.iter().enumerate() {
        let row = (n - k) as f64;
        let color = r.color;
        ch.draw_series(
            thin(r.events, bin)
                .into_iter()
                .map(|t| PathElement::new([(t, row - 0.36), (t, row + 0.36)], color.stroke_width(2))),
        )?;
    }
    Ok(())
}

/// `fig8_trigger_instants`: one raster row per UAV, a tick per broadcast.
pub fn fig8<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "Broadcast instants per UAV and channel (cf. Fig. 8) — {}",
            style::run_tag(run)
        ),
    )?;
    let x = style::t_range(run);
    for (pos, (area, &c)) in body.split_evenly((2, 2)).iter().zip(&PAPER_ORDER).enumerate() {
        let rows: Vec<RasterRow> = run
            .uavs
            .iter()
            .map(|u| RasterRow {
                label: format!("UAV {} ({})", u.id, u.triggers[c].len()),
                color: colours::uav_color(u.id),
                events: &u.triggers[c],
            })
            .collect();
        let caption = format!("{} — broadcasts (count)", style::channel_caption(pos, c));
        raster_panel(area, &caption, &run.marks, x.clone(), &rows)?;
    }
    Ok(())
}

/// `fig8_uav2_broadcasts`: UAV 2's triggered signal, the values it sent and the value its
/// neighbours hold between broadcasts (cf. Fig. 8 and the reference picture).
pub fn fig8_focus<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let Some(u) = run.focus() else { return Ok(()) };
    let body = style::title(
        root,
        &format!(
            "UAV {}: triggered signals, values sent (dots) and held (cf. Fig. 8) — {}",
            u.id,
            style::run_tag(run)
        ),
    )?;
    let x = style::t_range(run);
    for (pos, (area, &c)) in body.split_evenly((2, 2)).iter().zip(&PAPER_ORDER).enumerate() {
        let (col, unit) = SIGNAL[c];
        let ev = &u.triggers[c];
        let held = hold(ev, x.end);
        let mut lines = vec![Curve::new(u.s(col), BLACK, "signal")];
        let markers = ev.len() <= MAX_MARKERS;
        if markers {
            lines.push(Curve::new(&held, colours::ORANGE, "held by neighbours").width(2));
        }
        let y = style::y_range(lines.iter().map(|l| l.pts), &x);
        let caption = format!("{} — {} broadcasts", style::channel_caption(pos, c), ev.len());
        let yy = (y.start, y.end);
        let mut ch = panel::chart(area, &caption, "t (s)", unit, x.clone(), y)?;
        panel::overlay(&mut ch, &run.marks, yy, false)?;
        panel::curves(&mut ch, &lines, |v| v)?;
        if markers {
            ch.draw_series(ev.iter().map(|&p| Circle::new(p, 3, colours::MAIN_RED.filled())))?
                .label("sent")
                .legend(|(x, y)| Circle::new((x + 10, y), 3, colours::MAIN_RED.filled()));
        }
        if pos == 0 {
            panel::legend(&mut ch, SeriesLabelPosition::UpperRight)?;
        }
    }
    Ok(())
}

/// Zero-order hold of the sent values until the next broadcast (or `t_end`).
fn hold(ev: &[(f64, f64)], t_end: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * ev.len());
    for (k, &(t, v)) in ev.iter().enumerate() {
        let next = ev.get(k + 1).map_or(t_end, |p| p.0);
        out.push((t, v));
        out.push((next, v));
    }
    out
}

/// One series of inter-event intervals.
pub struct IntervalSeries {
    pub label: String,
    pub color: RGBColor,
    /// `(t_k, t_k − t_{k−1})` (s).
    pub points: Vec<(f64, f64)>,
    /// Draw as stems (the highlighted series) rather than dots on a thin line.
    pub stems: bool,
}

/// A panel of interval series, drawn in order (the last on top).
pub fn interval_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    marks: &Marks,
    x: Range<f64>,
    series: &[IntervalSeries],
    legend: bool,
) -> DrawResult {
    let top = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold(0.0f64, f64::max);
    let y = 0.0..if top > 0.0 { top * 1.12 } else { 1.0 };
    let mut ch = panel::chart(area, caption, "t (s)", "interval (s)", x, y.clone())?;
    panel::overlay(&mut ch, marks, (y.start, y.end), false)?;
    for s in series {
        let color = s.color;
        if s.points.len() > MAX_MARKERS {
            let mut d = MinMax::new(bucket_size(s.points.len(), 2000));
            s.points.iter().for_each(|p| d.push(p.0, p.1));
            let pts = d.finish();
            panel::curves(&mut ch, &[Curve::new(&pts, color, &s.label).width(2)], |v| v)?;
            continue;
        }
        if s.stems {
            ch.draw_series(
                s.points
                    .iter()
                    .map(|&(t, d)| PathElement::new([(t, 0.0), (t, d)], color.mix(0.8).stroke_width(1))),
            )?;
        } else {
            ch.draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.mix(0.5).stroke_width(1),
            ))?;
        }
        ch.draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled())))?
            .label(s.label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
    }
    if legend {
        panel::legend(&mut ch, SeriesLabelPosition::LowerRight)?;
    }
    Ok(())
}

/// `fig9_intervals`: inter-event intervals against time, UAV 2 as stems, the others as dots.
pub fn fig9<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> DrawResult {
    let focus = run.focus().map(|u| u.id);
    let body = style::title(
        root,
        &format!("Inter-event intervals (cf. Fig. 9) — {}", style::run_tag(run)),
    )?;
    let x = style::t_range(run);
    for (pos, (area, &c)) in body.split_evenly((2, 2)).iter().zip(&PAPER_ORDER).enumerate() {
        let mut caption = style::channel_caption(pos, c);
        if let Some(m) = focus.and_then(|id| run.summary.uavs.iter().find(|s| s.id == id)) {
            let cm = m.channels.get(c);
            if let (Some(lo), Some(avg)) = (cm.min_interval_s, cm.avg_interval_s) {
                caption.push_str(&format!(" — UAV {}: min {lo:.3} s, mean {avg:.3} s", m.id));
            }
        }
        // The focus UAV last, on top.
        let mut uavs: Vec<&Trace> = run.uavs.iter().filter(|u| Some(u.id) != focus).collect();
        uavs.extend(run.uavs.iter().filter(|u| Some(u.id) == focus));
        let series: Vec<IntervalSeries> = uavs
            .iter()
            .map(|u| IntervalSeries {
                label: if Some(u.id) == focus {
                    format!("UAV {} (stems)", u.id)
                } else {
                    format!("UAV {}", u.id)
                },
                color: colours::uav_color(u.id),
                points: intervals(&u.triggers[c]),
                stems: Some(u.id) == focus,
            })
            .collect();
        interval_panel(area, &caption, &run.marks, x.clone(), &series, pos == 0)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_intervals_and_hold() {
        let ev = [(0.0, 1.0), (0.4, 2.0), (1.0, 3.0)];
        let iv = intervals(&ev);
        assert_eq!(iv.len(), 2);
        assert!((iv[0].1 - 0.4).abs() < 1e-12 && (iv[1].1 - 0.6).abs() < 1e-12);
        assert_eq!(iv[1].0, 1.0);
        assert!(intervals(&ev[..1]).is_empty());
        let h = hold(&ev, 2.0);
        assert_eq!(
            h,
            vec![(0.0, 1.0), (0.4, 1.0), (0.4, 2.0), (1.0, 2.0), (1.0, 3.0), (2.0, 3.0)]
        );
    }

    #[test]
    fn figures_thin_keeps_one_event_per_bin() {
        let ev: Vec<(f64, f64)> = (0..100).map(|k| (k as f64 * 0.005, 0.0)).collect();
        let t = thin(&ev, 0.02);
        assert_eq!(t.len(), 25);
        assert_eq!(t[0], 0.0);
    }
}

//! Figures across runs (one colour per run label): UAV 2's errors under each mechanism (Fig. 10),
//! message and monitoring counts (Table 3), and the single-run figures of UAV 2 side by side.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{Marker, Marks, Run, Trace};
use super::output::DrawResult;
use super::style::{self, Curve, PAPER_ORDER};
use super::tracking::{self, Grid, COMMAND, STATE};
use super::triggers::{self, IntervalSeries, RasterRow, SIGNAL};
use dstc_core::CHANNELS;

/// The compared runs with their labels and colours.
pub struct RunSet<'a> {
    pub runs: Vec<Entry<'a>>,
    pub marks: Marks,
    pub x: Range<f64>,
}

pub struct Entry<'a> {
    pub label: &'a str,
    pub run: &'a Run,
    pub color: RGBColor,
}

impl Entry<'_> {
    fn focus(&self) -> Option<&Trace> {
        self.run.focus()
    }
}

impl<'a> RunSet<'a> {
    pub fn new(runs: &'a [(String, Run)]) -> Self {
        let labels: Vec<String> = runs.iter().map(|(l, _)| l.clone()).collect();
        let colors = style::label_colors(&labels);
        let runs: Vec<Entry> = runs
            .iter()
            .zip(colors)
            .map(|((label, run), color)| Entry { label, run, color })
            .collect();
        // Windows of the first run that has them; every run's faults, named by its label.
        let windows = runs
            .iter()
            .map(|e| &e.run.marks.windows)
            .find(|w| !w.is_empty())
            .cloned()
            .unwrap_or_default();
        let markers = runs
            .iter()
            .flat_map(|e| {
                e.run.marks.markers.iter().map(|m| Marker {
                    label: format!("{}: {}", e.label, m.label),
                    ..m.clone()
                })
            })
            .collect();
        let end = runs.iter().map(|e| style::t_range(e.run).end).fold(0.0, f64::max);
        Self {
            runs,
            marks: Marks { windows, markers },
            x: 0.0..if end > 0.0 { end } else { 1.0 },
        }
    }

    fn focus_id(&self) -> u32 {
        self.runs.first().and_then(|e| e.focus()).map_or(2, |u| u.id)
    }

    fn tag(&self) -> String {
        let labels: Vec<&str> = self.runs.iter().map(|e| e.label).collect();
        labels.join(" / ")
    }

    /// Zoom start per channel: the prescribed time of the first run.
    fn zoom_from(&self) -> [f64; 4] {
        [0, 1, 2, 3].map(|c| self.runs.first().map_or(0.0, |e| e.run.t_f(c)))
    }
}

/// `fig10_mechanisms_errors`: UAV 2's raw errors under every run.
pub fn fig10<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let g = Grid {
        title: format!(
            "UAV {}: raw errors e under each mechanism (cf. Fig. 10) — {}",
            s.focus_id(),
            s.tag()
        ),
        marks: &s.marks,
        x: s.x.clone(),
        zoom_from: s.zoom_from(),
        y_name: "e",
    };
    tracking::error_grid(root, &g, |c| {
        let col = format!("e_{}", CHANNELS[c]);
        let n = s.runs.len();
        let lines = s
            .runs
            .iter()
            .enumerate()
            .filter_map(|(k, e)| {
                e.focus()
                    .map(|u| Curve::new(u.s(&col), e.color, e.label).width(style::stacked_width(k, n)))
            })
            .collect();
        (lines, Vec::new())
    })
}

/// `compare_transformed_errors`: UAV 2's E with each run's boundaries.
pub fn transformed<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let g = Grid {
        title: format!(
            "UAV {}: transformed errors E and boundaries L, U per run (cf. Figs. 6–7) — {}",
            s.focus_id(),
            s.tag()
        ),
        marks: &s.marks,
        x: s.x.clone(),
        zoom_from: s.zoom_from(),
        y_name: "E",
    };
    tracking::error_grid(root, &g, |c| {
        let ch = CHANNELS[c];
        let mut lines = Vec::new();
        for e in &s.runs {
            if let Some(u) = e.focus() {
                lines.push(Curve::new(u.s(&format!("U_{ch}")), e.color, "").dashed());
                lines.push(Curve::new(u.s(&format!("L_{ch}")), e.color, "").dashed());
            }
        }
        let n = s.runs.len();
        for (k, e) in s.runs.iter().enumerate() {
            if let Some(u) = e.focus() {
                let label = format!("{} (L, U dashed)", e.label);
                lines.push(Curve::new(u.s(&format!("E_{ch}")), e.color, &label).width(style::stacked_width(k, n)));
            }
        }
        (lines, Vec::new())
    })
}

/// 2×2 time panels of one focus-UAV column per channel (paper order), one curve per run.
fn focus_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &RunSet,
    title: &str,
    panel: impl Fn(usize) -> (String, String, String, Option<String>),
) -> DrawResult {
    let body = style::title(root, title)?;
    for (pos, area) in body.split_evenly((2, 2)).iter().enumerate() {
        let (caption, col, unit, command) = panel(pos);
        let mut lines: Vec<Curve> = Vec::new();
        if let (Some(cmd), Some(u)) = (&command, s.runs.first().and_then(|e| e.focus())) {
            lines.push(Curve::new(u.s(cmd), BLACK, "command").dashed());
        }
        let n = s.runs.len();
        for (k, e) in s.runs.iter().enumerate() {
            if let Some(u) = e.focus() {
                lines.push(Curve::new(u.s(&col), e.color, e.label).width(style::stacked_width(k, n)));
            }
        }
        let y = style::y_range(lines.iter().map(|l| l.pts), &s.x);
        let legend = (pos == 0).then_some(SeriesLabelPosition::UpperRight);
        style::time_panel(area, &caption, &unit, &s.marks, s.x.clone(), y, &[], &lines, legend)?;
    }
    Ok(())
}

/// `compare_attitude_speed`: UAV 2's attitude and speed per run with the command (cf. Fig. 5).
pub fn states<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let title = format!(
        "UAV {}: attitude and speed per run (cf. Fig. 5) — {}",
        s.focus_id(),
        s.tag()
    );
    focus_panels(root, s, &title, |pos| {
        let c = PAPER_ORDER[pos];
        let unit = ["V (m/s)", "φ (deg)", "θ (deg)", "ψ (deg)"][c];
        (
            style::channel_caption(pos, c),
            STATE[c].into(),
            unit.into(),
            Some(COMMAND[c].into()),
        )
    })
}

/// `compare_controls`: UAV 2's thrust and deflections per run.
pub fn controls<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    const P: [(&str, &str, &str); 4] = [
        ("Px", "(a) thrust Px", "Px (N)"),
        ("delta_a", "(b) aileron δa", "δa (deg)"),
        ("delta_e", "(c) elevator δe", "δe (deg)"),
        ("delta_r", "(d) rudder δr", "δr (deg)"),
    ];
    let title = format!("UAV {}: control inputs per run — {}", s.focus_id(), s.tag());
    focus_panels(root, s, &title, |pos| {
        let (col, cap, unit) = P[pos];
        (cap.into(), col.into(), unit.into(), None)
    })
}

/// `compare_lyapunov`: the computable Lyapunov parts of every run (cf. Fig. 4b,c).
pub fn lyapunov<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "Lyapunov functions, computable part, per run (cf. Fig. 4b,c) — {}",
            s.tag()
        ),
    )?;
    let panels = body.split_evenly((1, 2));
    for (k, area) in panels.iter().enumerate() {
        // The υ-form only (the paper's candidates); the E-forms are in each run's fig4bc.
        let n = s.runs.len();
        let lines: Vec<Curve> = s
            .runs
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let l = &e.run.lyapunov;
                let main = if k == 0 { &l.velocity } else { &l.attitude };
                Curve::new(main, e.color, e.label).width(style::stacked_width(i, n))
            })
            .collect();
        let (caption, y_label) = if k == 0 {
            ("(b) velocity layer: ½Συ_V²", "L₂ part (log)")
        } else {
            ("(c) attitude layer: ½Σ(|υ_φ|² + |e_ω|²)", "L₄ part (log)")
        };
        style::log_panel(area, caption, y_label, &s.marks, s.x.clone(), &lines)?;
    }
    Ok(())
}

/// `compare_trigger_instants`: UAV 2's broadcasts, one raster row per run (cf. Fig. 8).
pub fn instants<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "UAV {}: broadcast instants per run (cf. Fig. 8) — {}",
            s.focus_id(),
            s.tag()
        ),
    )?;
    for (pos, (area, &c)) in body.split_evenly((2, 2)).iter().zip(&PAPER_ORDER).enumerate() {
        let rows: Vec<RasterRow> = s
            .runs
            .iter()
            .filter_map(|e| {
                e.focus().map(|u| RasterRow {
                    label: format!("{} ({})", e.label, u.triggers[c].len()),
                    color: e.color,
                    events: &u.triggers[c],
                })
            })
            .collect();
        let caption = format!("{} — {}", style::channel_caption(pos, c), SIGNAL[c].1);
        triggers::raster_panel(area, &caption, &s.marks, s.x.clone(), &rows)?;
    }
    Ok(())
}

/// `compare_intervals`: UAV 2's inter-event intervals per run (cf. Fig. 9).
pub fn intervals<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let body = style::title(
        root,
        &format!(
            "UAV {}: inter-event intervals per run (cf. Fig. 9) — {}",
            s.focus_id(),
            s.tag()
        ),
    )?;
    for (pos, (area, &c)) in body.split_evenly((2, 2)).iter().zip(&PAPER_ORDER).enumerate() {
        let series: Vec<IntervalSeries> = s
            .runs
            .iter()
            .filter_map(|e| {
                e.focus().map(|u| {
                    let points = triggers::intervals(&u.triggers[c]);
                    let label = if points.is_empty() {
                        format!("{} (≤ 1 broadcast, no interval)", e.label)
                    } else {
                        e.label.to_string()
                    };
                    IntervalSeries {
                        label,
                        color: e.color,
                        points,
                        stems: false,
                    }
                })
            })
            .collect();
        triggers::interval_panel(
            area,
            &style::channel_caption(pos, c),
            &s.marks,
            s.x.clone(),
            &series,
            pos == 0,
        )?;
    }
    Ok(())
}

/// Σ over UAVs and channels of (broadcasts, monitoring) in the Table-3 window.
pub fn window_counts(run: &Run) -> (u64, u64) {
    run.summary.uavs.iter().fold((0, 0), |(b, m), u| {
        (0..4).fold((b, m), |(b, m), c| {
            let ch = u.channels.get(c);
            (b + ch.triggers_window, m + ch.monitoring_window)
        })
    })
}

/// A category axis: labels at the integers 0..n.
fn category_fmt(labels: &[String]) -> impl Fn(&f64) -> String + '_ {
    move |v: &f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
            labels[i as usize].clone()
        } else {
            String::new()
        }
    }
}

/// `messages_vs_monitoring`: per run, broadcasts sent and trigger-rule evaluations in the
/// Table-3 window (all UAVs, all channels), log scale, against every-step sampling.
pub fn messages<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let window = s
        .runs
        .first()
        .map_or(25.0, |e| e.run.window_s().min(e.run.summary.t_end));
    let body = style::title(
        root,
        &format!(
            "Broadcasts sent vs monitoring, first {} s, all UAVs and channels (cf. Table 3)",
            style::secs(window)
        ),
    )?;
    let counts: Vec<(u64, u64)> = s.runs.iter().map(|e| window_counts(e.run)).collect();
    // What sampling every step would cost: 4 channels × N × window steps.
    let every: Vec<f64> = s
        .runs
        .iter()
        .map(|e| {
            4.0 * e.run.summary.agents as f64 * (e.run.window_s().min(e.run.summary.t_end) / e.run.summary.dt).round()
        })
        .collect();
    let top = counts
        .iter()
        .map(|c| c.0.max(c.1) as f64)
        .chain(every.iter().copied())
        .fold(1.0, f64::max);
    // Category labels carry the share of every-step sampling each run needed.
    let labels: Vec<String> = s
        .runs
        .iter()
        .zip(&counts)
        .zip(&every)
        .map(|((e, &(sent, _)), &all)| format!("{} ({:.2} %)", e.label, 100.0 * sent as f64 / all.max(1.0)))
        .collect();
    let fmt = category_fmt(&labels);
    let n = s.runs.len();
    // Headroom above the bars for the legend.
    let (lo, hi) = (0.5, top * 60.0);
    let mut ch = ChartBuilder::on(&body)
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(90)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, (lo..hi).log_scale())?;
    let yfmt = |v: &f64| format!("{v:.0e}");
    ch.configure_mesh()
        .disable_x_mesh()
        .x_labels(n + 1)
        .x_label_formatter(&fmt)
        .y_label_formatter(&yfmt)
        .y_desc("count in the window (log)")
        .label_style(style::font(15))
        .axis_desc_style(style::font(16))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(BLACK.mix(0.04))
        .draw()?;
    for (i, ((e, &(sent, monitored)), &all)) in s.runs.iter().zip(&counts).zip(&every).enumerate() {
        let x = i as f64;
        ch.draw_series(DashedLineSeries::new(
            [(x - 0.45, all), (x + 0.45, all)],
            6,
            4,
            BLACK.stroke_width(1),
        ))?;
        let bars = [
            (x - 0.36, x - 0.02, sent, e.color.filled()),
            (x + 0.02, x + 0.36, monitored, e.color.mix(0.35).filled()),
        ];
        for (x0, x1, v, fill) in bars {
            let top = (v as f64).max(lo);
            ch.draw_series([Rectangle::new([(x0, lo), (x1, top)], fill)])?;
            ch.draw_series([Rectangle::new([(x0, lo), (x1, top)], e.color.stroke_width(1))])?;
            let text = format!("{v}");
            let style = style::font(14).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Bottom,
            ));
            ch.draw_series([Text::new(text, ((x0 + x1) / 2.0, top * 1.6), style)])?;
        }
    }
    // Legend entries for the two bar kinds and the reference line.
    let grey = RGBColor(90, 90, 90);
    ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label("broadcasts sent (solid)")
        .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], grey.filled()));
    ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label("monitoring = rule evaluations (light)")
        .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], grey.mix(0.35).filled()));
    ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label("every step (4 × N × window / Δt); (x %) = sent / every step")
        .legend(|(x, y)| plotters::element::DashedPathElement::new([(x, y), (x + 24, y)], 6, 3, BLACK.stroke_width(1)));
    style::legend(&mut ch, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}

/// `compare_metrics`: Table-2/3 metrics of UAV 2 per channel, one bar per run.
pub fn metrics<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &RunSet) -> DrawResult {
    let id = s.focus_id();
    let body = style::title(
        root,
        &format!(
            "UAV {id}: error metrics per channel and run (cf. Tables 2–3) — {}",
            s.tag()
        ),
    )?;
    type Get = fn(&dstc_core::metrics::ChannelMetrics) -> f64;
    let panels: [(&str, Get); 4] = [
        ("ISE (unit² · s)", |m| m.ise),
        ("ITAE (unit · s²)", |m| m.itae),
        ("RMSE (m/s or deg)", |m| m.rmse),
        ("broadcasts in the window", |m| m.triggers_window as f64),
    ];
    let groups: Vec<String> = PAPER_ORDER
        .iter()
        .map(|&c| ["V (m/s)", "φ (deg)", "θ (deg)", "ψ (deg)"][c].to_string())
        .collect();
    let fmt = category_fmt(&groups);
    let n = s.runs.len().max(1) as f64;
    for (area, (name, get)) in body.split_evenly((2, 2)).iter().zip(panels) {
        let vals: Vec<Vec<Option<f64>>> = s
            .runs
            .iter()
            .map(|e| {
                let u = e.run.summary.uavs.iter().find(|u| u.id == id);
                PAPER_ORDER.iter().map(|&c| u.map(|u| get(u.channels.get(c)))).collect()
            })
            .collect();
        let top = vals
            .iter()
            .flatten()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let y = 0.0..if top > 0.0 { top * 1.18 } else { 1.0 };
        let mut ch = ChartBuilder::on(area)
            .caption(name, style::font(18))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(72)
            .build_cartesian_2d(-0.5..3.5, y)?;
        ch.configure_mesh()
            .disable_x_mesh()
            .x_labels(5)
            .x_label_formatter(&fmt)
            .label_style(style::font(14))
            .bold_line_style(BLACK.mix(0.12))
            .light_line_style(BLACK.mix(0.04))
            .draw()?;
        let w = 0.8 / n;
        for (r, (e, v)) in s.runs.iter().zip(&vals).enumerate() {
            let bars = v.iter().enumerate().filter_map(|(g, v)| {
                let v = (*v)?;
                let x0 = g as f64 - 0.4 + r as f64 * w;
                Some(Rectangle::new([(x0, 0.0), (x0 + w * 0.92, v)], e.color.filled()))
            });
            let color = e.color;
            ch.draw_series(bars)?
                .label(e.label.to_string())
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], color.filled()));
        }
        style::legend(&mut ch, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}

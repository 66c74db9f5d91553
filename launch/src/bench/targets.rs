//! The targets, judged on the main rows of a bench (for the multi-process ones, in the
//! shape measured: one process per UAV unless `--agents-per-process` says otherwise).

use serde::Serialize;

use super::plan::Plan;
use super::rows::{ModeFit, Row};
use super::Mode;

/// One target and how the bench met it.
#[derive(Clone, Debug, Serialize)]
pub struct Target {
    pub what: String,
    pub measured: Option<f64>,
    pub limit: f64,
    pub unit: &'static str,
    /// None: not measured in this invocation.
    pub met: Option<bool>,
}

impl Target {
    fn new(what: String, measured: Option<f64>, limit: f64, unit: &'static str) -> Self {
        Self {
            what,
            measured,
            limit,
            unit,
            met: measured.map(|m| m <= limit),
        }
    }
}

/// `, K agents per process` for K > 1.
pub fn shape_text(k: usize) -> String {
    if k > 1 {
        format!(", {k} agents per process")
    } else {
        String::new()
    }
}

/// Every target: in-process, multi-process, growth.
pub fn targets(rows: &[Row], fits: &[ModeFit], p: &Plan) -> Vec<Target> {
    let mut t = in_process(rows, p);
    t.extend(multi_process(rows, p));
    let shape = shape_text(p.agents_per_process);
    for mode in [Mode::InProcess, Mode::MultiProcess] {
        t.push(Target::new(
            format!(
                "{}: growth exponent at the largest N (1 = linear){}",
                mode.name(),
                if mode == Mode::MultiProcess { shape.as_str() } else { "" }
            ),
            fits.iter().find(|f| f.mode == mode).and_then(|f| f.tail_exponent),
            // 10 % over linear is within this machine's run-to-run noise.
            1.1,
            "",
        ));
    }
    t
}

fn main_row(rows: &[Row], mode: Mode, n: usize) -> Option<&Row> {
    rows.iter().find(|r| r.mode == mode && r.agents == n && r.main)
}

/// The in-process targets, for the paper's 30 s (6000 steps): µs per step × 6000.
fn in_process(rows: &[Row], p: &Plan) -> Vec<Target> {
    let steps_30s = (30.0 / p.dt_s).round();
    let horizon = if (p.t_end_s - 30.0).abs() < 1e-9 {
        String::new()
    } else {
        format!(" (from {} s runs)", p.t_end_s)
    };
    let ip = |n| main_row(rows, Mode::InProcess, n).and_then(|r| r.us_per_step);
    // The loop's CPU time too: on a shared machine the wall time includes waiting for a CPU.
    let ip_cpu = |n| main_row(rows, Mode::InProcess, n).and_then(|r| r.cpu_us_per_step);
    vec![
        Target::new(
            format!("in-process, paper (N = 3), 30 s, wall{horizon}"),
            ip(3).map(|u| u * steps_30s * 1e-3),
            30.0,
            "ms",
        ),
        Target::new(
            format!("in-process, paper (N = 3), 30 s, CPU time{horizon}"),
            ip_cpu(3).map(|u| u * steps_30s * 1e-3),
            30.0,
            "ms",
        ),
        Target::new(
            format!("in-process, N = 100, 30 s, wall{horizon}"),
            ip(100).map(|u| u * steps_30s * 1e-6),
            1.0,
            "s",
        ),
    ]
}

/// The multi-process targets: the ratio to the floor (worst over N) and the step time.
fn multi_process(rows: &[Row], p: &Plan) -> Vec<Target> {
    let shape = shape_text(p.agents_per_process);
    let mp = |n| main_row(rows, Mode::MultiProcess, n);
    let worst = rows
        .iter()
        .filter(|r| r.mode == Mode::MultiProcess && r.main)
        .filter_map(|r| r.floor_ratio.map(|x| (x, r.agents)))
        .reduce(|a, b| if b.0 > a.0 { b } else { a });
    vec![
        Target::new(
            match worst {
                Some((_, n)) => format!("multi-process / floor, worst over N (N = {n}){shape}"),
                None => format!("multi-process / floor, worst over N{shape}"),
            },
            worst.map(|w| w.0),
            1.3,
            "×",
        ),
        Target::new(
            format!("multi-process, N = 3, per step{shape}"),
            mp(3).and_then(|r| r.us_per_step),
            60.0,
            "µs",
        ),
        Target::new(
            format!("multi-process, N = 100, per step{shape}"),
            mp(100).and_then(|r| r.us_per_step).map(|u| u * 1e-3),
            1.5,
            "ms",
        ),
    ]
}

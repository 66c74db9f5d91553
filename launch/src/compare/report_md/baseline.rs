//! The report's fair baseline: each tunable mechanism at DSTCM's accuracy, the sweep behind it,
//! the same rule at other tolerances, and how flat "equal accuracy" is.

use std::fmt::Write;

use super::{opt, sci};
use crate::compare::tables::Tables;
use crate::compare::tune::{self, Tuning};

pub fn baseline(o: &mut String, t: &Tables) {
    let _ = writeln!(o, "## Fair baseline at equal accuracy\n");
    let _ = writeln!(
        o,
        "With the paper's σ₁ = 0.001, DETCM and SETCM fire only at t = 0 (model.md §9.4: an event needs \
         |ξ| ≥ √(Θ/σ₁) ≥ 31.6, which υ_V and e_ω never reach), so their neighbours fly the whole run \
         on the initial values, and their \"message count\" is no baseline. Compare therefore searches, \
         for each, the σ₁ at which it is **as accurate as DSTCM**, with in-process runs (bit-identical \
         to the multi-process ones), and then runs that σ₁ across processes like the rest. Every \
         mechanism that declares a tunable weight is searched the same way over its weight; here: {}.\n",
        t.baseline
            .iter()
            .map(|b| format!("{} ({})", b.mechanism, b.symbol))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        o,
        "*Accuracy* = {}. ITAE is the Table-2 column in which the mechanisms differ (stale \
         neighbour values leave late residuals); ISE and RMSE move only in the 3rd–4th digit \
         whatever the mechanism (model.md §12.1), so \"equal RMSE\" would be met by any σ₁, even the \
         degenerate one. *Equal* = the ratio is at most 1 + {} %. Search: σ₁ on a log grid \
         σ₁·10^(j/2) over 10 decades; the chosen σ₁ is the smallest from which on every grid point \
         passes (accuracy is not monotone at small σ₁, where a few late events can make things \
         worse), refined by six bisections in log σ₁.\n",
        t.accuracy.measure, t.accuracy.tolerance_pct
    );
    let _ = writeln!(
        o,
        "| mechanism | run | weight | broadcasts | × DSTCM | accuracy ratio | UAV {} monitorings in {} s (DSTCM) | reached |",
        t.focus_uav, t.window_s
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    for b in &t.baseline {
        let _ = writeln!(
            o,
            "| {} | {} | {} = {} | {} | {:.2} | {} | {} ({}) | {} |",
            b.mechanism,
            b.run,
            b.symbol,
            sci(b.weight),
            b.broadcasts_sent,
            b.messages_ratio,
            opt(b.accuracy_ratio, 4),
            b.monitoring_window,
            b.dstcm_monitoring_window,
            if b.reached { "yes" } else { "no" }
        );
    }
    let names: Vec<&String> = t.tuning.keys().collect();
    if let Some(first) = names.first().and_then(|n| t.tuning.get(*n)) {
        let _ = writeln!(
            o,
            "\nThe sweep (in-process; ratio ∞ = diverged; RMSE spread = largest |RMSE/RMSE_DSTCM − 1| \
             over the channels):\n"
        );
        sweep(o, t, &names, first);
        other_tolerances(o, t);
        flatness(o, t);
    }
}

/// The sweep's grid, one row per grid point, the columns of every tuned mechanism side by side.
fn sweep(o: &mut String, t: &Tables, names: &[&String], first: &Tuning) {
    // One grid column per distinct tuned parameter (σ₁ for DETCM and SETCM alike).
    let own = |n: &String| t.tuning[n].parameter != first.parameter;
    let mut head = format!("| {} |", first.symbol);
    let mut rule = String::from("|---|");
    for n in names {
        if own(n) {
            let _ = write!(head, " {n} {} |", t.tuning[*n].symbol);
            rule.push_str("---|");
        }
        let _ = write!(head, " {n} sent | {n} accuracy | {n} RMSE spread % |");
        rule.push_str("---|---|---|");
    }
    let _ = writeln!(o, "{head}\n{rule}");
    for (i, p) in first.sweep.iter().enumerate() {
        let mut line = format!("| {} |", sci(p.weight));
        for n in names {
            if let Some(q) = t.tuning[*n].sweep.get(i) {
                if own(n) {
                    let _ = write!(line, " {} |", sci(q.weight));
                }
                let _ = write!(
                    line,
                    " {} | {}{} | {:.3} |",
                    q.broadcasts_sent,
                    if q.accuracy_ratio.is_finite() {
                        format!("{:.4}", q.accuracy_ratio)
                    } else {
                        "∞".into()
                    },
                    if q.passes { " ✓" } else { "" },
                    100.0 * q.rmse_spread
                );
            }
        }
        let _ = writeln!(o, "{line}");
    }
}

/// The same rule at other tolerances, on the grid (no bisection): how much the verdict depends
/// on what "equal" means.
fn other_tolerances(o: &mut String, t: &Tables) {
    let dstcm_sent = t.runs.get("dstcm").map_or(0, |r| r.messages.broadcasts_sent);
    let mut other = Vec::new();
    for tol in [2.0, 5.0, 10.0].into_iter().filter(|x| *x != t.accuracy.tolerance_pct) {
        let picks: Vec<String> = t
            .tuning
            .iter()
            .map(|(n, x)| {
                let ok = |p: &tune::Point| p.completed && p.accuracy_ratio <= 1.0 + tol / 100.0;
                match dstc_core::tuning::first_stable(&x.sweep, ok) {
                    Some(i) => format!(
                        "{n} {} = {}, {} broadcasts ({:.2}× DSTCM)",
                        x.symbol,
                        sci(x.sweep[i].weight),
                        x.sweep[i].broadcasts_sent,
                        x.sweep[i].broadcasts_sent as f64 / dstcm_sent.max(1) as f64
                    ),
                    None => format!("{n} not reached"),
                }
            })
            .collect();
        other.push(format!("within {tol} %: {}", picks.join("; ")));
    }
    let _ = writeln!(
        o,
        "\nThe same rule at other tolerances, on the grid: {}.",
        other.join(" — ")
    );
}

/// How little RMSE moves over the whole sweep.
fn flatness(o: &mut String, t: &Tables) {
    let flat = t
        .tuning
        .values()
        .flat_map(|x| x.sweep.iter())
        .filter(|p| p.completed)
        .map(|p| p.rmse_spread)
        .fold(0.0, f64::max);
    let spread_of = |n: &str| {
        t.runs
            .get(n)
            .and_then(|r| r.rmse_spread)
            .map_or("—".into(), |x| format!("{:.2}", 100.0 * x))
    };
    let _ = writeln!(
        o,
        "\nHow flat \"equal accuracy\" is: over the whole sweep UAV {}'s RMSE never differs from \
         DSTCM's by more than {:.2} % in any channel (at the paper's σ₁, with 12 broadcasts: {} %; \
         at the tuned σ₁, with thousands: {} % and {} %). Only the time-weighted ITAE separates \
         the mechanisms, and how many messages \"equal\" costs depends on the tolerance: read the \
         sweep for other tolerances, or set `--tolerance-pct`.\n",
        t.focus_uav,
        100.0 * flat,
        spread_of("detcm"),
        spread_of("detcm-tuned"),
        spread_of("setcm-tuned"),
    );
}

//! The bench's text tables, printed at the end: the machine, one line per main measurement,
//! the policy sweep, the linear fits and the targets; and how numbers read in them.

use std::fmt::Write as _;

use super::report::Report;
use super::rows::{ModeFit, Row};
use super::stats::LinearFit;
use super::switch::SwitchCost;
use super::Mode;
use crate::policy::Policy;

/// `11.6 µs on one CPU, 17.2 µs across two`.
pub fn switch_text(c: &SwitchCost) -> String {
    let us = |v: f64| {
        if v.is_finite() {
            format!("{v:.1} µs")
        } else {
            "-".into()
        }
    };
    match c.across_cpus_us {
        Some(x) => format!("{} on one CPU, {} across two", us(c.same_cpu_us), us(x)),
        None => format!("{} on one CPU", us(c.same_cpu_us)),
    }
}

impl Report {
    /// The tables printed at the end.
    pub fn table(&self) -> String {
        let mut t = String::new();
        self.machine_lines(&mut t);
        let _ = writeln!(
            t,
            "{:<13} {:>4}  {:<18} {:>10} {:>9} {:>6}  {:<36} {:>7} {:>8} {:>7}",
            "mode", "N", "policy", "µs/step", "RT factor", "cores", "peak RSS MiB", "× floor", "× socket", "others"
        );
        for r in self.main_rows() {
            let _ = writeln!(t, "{}", line(r));
        }
        self.sweep_lines(&mut t);
        let _ = writeln!(t, "\nleast-squares fit µs/step = a + b·N:");
        for f in &self.fits {
            let _ = writeln!(t, "  {}", fit_label(f));
        }
        if let Some(o) = &self.over_floor {
            let _ = writeln!(t, "  {}", line_label("multi-process − floor", &o.fit, o.tail_exponent));
        }
        self.target_lines(&mut t);
        t
    }

    /// Where and how it was measured, and what the columns mean.
    fn machine_lines(&self, t: &mut String) {
        let m = &self.machine;
        let grouped = if self.agents_per_process > 1 {
            format!(
                "\nmulti-process runs and floors host up to {} agents per agent process (`--agents-per-process`)",
                self.agents_per_process
            )
        } else {
            String::new()
        };
        let _ = writeln!(
            t,
            "\n{} CPUs ({}), kernel {}; load {:.2} → {:.2}; {} s simulated, dt = {} ms, median of {}\n\
             wake-up round trip between two processes: {} at the start; {} at the end\n\
             (cores: CPU time of the run's processes / its wall time; others: cores other processes kept busy meanwhile;\n\
             floor: the same hops and broadcast services, as many broadcasts per step as the multi-process run had;\n\
             floor-socket: that loop on iceoryx2's stock service, whose events go through a Unix socket — a reference, not the targets' floor){grouped}",
            m.cpus,
            m.cpu_model,
            m.kernel,
            m.load_start[0],
            m.load_end[0],
            self.t_end_s,
            self.dt_s * 1e3,
            self.repeat,
            switch_text(&m.switch_start),
            m.switch_end.as_ref().map_or("-".into(), switch_text),
        );
    }

    /// The policy sweep, when more than the main policy was measured: per N and policy the
    /// floor and the multi-process run, then the fastest policy per N.
    fn sweep_lines(&self, t: &mut String) {
        if !self.rows.iter().any(|r| r.mode != Mode::InProcess && !r.main) {
            return;
        }
        let _ = writeln!(
            t,
            "\npolicy sweep (µs/step of the floor and the multi-process run, ratio = multi / floor; CPU µs per step of all processes; cores and others of the multi-process run):"
        );
        let _ = writeln!(
            t,
            "{:>4}  {:<18} {:>10} {:>10} {:>7} {:>11} {:>11} {:>6} {:>7}",
            "N", "policy", "floor", "multi", "ratio", "floor CPU", "multi CPU", "cores", "others"
        );
        let mut ns: Vec<usize> = self.rows.iter().map(|r| r.agents).collect();
        ns.dedup();
        for n in ns {
            self.sweep_rows(t, n);
        }
        let _ = writeln!(t, "(* = the main policy)");
        for b in &self.best {
            let _ = writeln!(
                t,
                "fastest at N = {}: {} ({:.1} µs/step){}",
                b.agents,
                b.policy.label(),
                b.us_per_step,
                b.main_over_best
                    .map(|x| format!("; the main policy is {x:.2}× that"))
                    .unwrap_or_default()
            );
        }
    }

    /// The sweep's lines of N = `n`: the policies measured at this N, in the order they ran.
    fn sweep_rows(&self, t: &mut String, n: usize) {
        let mut pols: Vec<Policy> = Vec::new();
        for r in self.rows.iter().filter(|r| r.agents == n) {
            if let Some(q) = r.policy.filter(|q| !pols.contains(q)) {
                pols.push(q);
            }
        }
        for pol in pols {
            let find = |mode| {
                self.rows
                    .iter()
                    .find(|r| r.mode == mode && r.agents == n && r.policy == Some(pol))
            };
            let (f, mp) = (find(Mode::Floor), find(Mode::MultiProcess));
            if f.is_none() && mp.is_none() {
                continue;
            }
            let main = f.or(mp).is_some_and(|r| r.main);
            let _ = writeln!(
                t,
                "{:>4}  {:<18} {:>10} {:>10} {:>7} {:>11} {:>11} {:>6} {:>7}",
                n,
                format!("{}{}", pol.label(), if main { " *" } else { "" }),
                num(f.and_then(|r| r.us_per_step), 1),
                num(mp.and_then(|r| r.us_per_step), 1),
                num(mp.and_then(|r| r.floor_ratio), 2),
                num(f.and_then(|r| r.cpu_us_per_step), 0),
                num(mp.and_then(|r| r.cpu_us_per_step), 0),
                num(mp.and_then(|r| r.cores), 2),
                num(mp.map(|r| r.other_cores_mean), 2),
            );
        }
    }

    /// Each target, measured against its limit, and the reference against stock iceoryx2.
    fn target_lines(&self, t: &mut String) {
        let _ = writeln!(t, "\ntargets:");
        let width = self
            .targets
            .iter()
            .map(|g| g.what.chars().count())
            .max()
            .unwrap_or(0)
            .max(62);
        for g in &self.targets {
            let unit = |v: String| format!("{v} {}", g.unit).trim_end().to_string();
            let _ = writeln!(
                t,
                "  {:<width$} {:>10}  (≤ {:<8})  {}",
                g.what,
                g.measured.map_or("-".into(), |m| unit(sig_against(m, g.limit))),
                unit(sig(g.limit)),
                match g.met {
                    Some(true) => "met",
                    Some(false) => "NOT MET",
                    None => "not measured",
                }
            );
        }
        // The same ratio against stock iceoryx2: what the run costs over a plain iceoryx2
        // loop, not what it adds to its own transport (which the target above judges).
        let socket = self
            .main_rows()
            .filter(|r| r.mode == Mode::MultiProcess)
            .filter_map(|r| r.socket_floor_ratio.map(|x| (x, r.agents)))
            .reduce(|a, b| if b.0 > a.0 { b } else { a });
        if let Some((x, n)) = socket {
            let _ = writeln!(
                t,
                "reference: multi-process / floor-socket (stock iceoryx2), worst over N: {x:.2} × (N = {n})"
            );
        }
        if self.targets.iter().any(|g| g.met == Some(false)) {
            let _ = writeln!(
                t,
                "what a missed target is made of: docs/BENCHMARKS.md (\"Why the ratio stays above 1.3\", \"Growth\")"
            );
        }
    }
}

/// `multi-process: µs = 12.3 + 20.1·N (R² = 0.998)`.
pub fn fit_label(f: &ModeFit) -> String {
    line_label(f.mode.name(), &f.fit, f.tail_exponent)
}

/// `<what>: µs = a + b·N (R² = …)`, with the growth exponent at the largest N when known.
fn line_label(what: &str, fit: &LinearFit, tail_exponent: Option<f64>) -> String {
    format!(
        "{what}: µs = {} + {}·N (R² = {:.3}){}",
        sig(fit.a),
        sig(fit.b),
        fit.r2,
        tail_exponent
            .map(|e| format!(", growth exponent {e:.2} at the largest N"))
            .unwrap_or_default()
    )
}

/// Three significant digits, plain notation.
pub fn sig(x: f64) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    let a = x.abs();
    let decimals = if a >= 100.0 {
        0
    } else if a >= 10.0 {
        1
    } else if a >= 1.0 {
        2
    } else {
        3
    };
    format!("{x:.decimals$}")
}

/// [`sig`], with as many more decimals (up to 6) as it takes to tell `x` from `limit`: a
/// verdict of "1.10 (≤ 1.10) NOT MET" reads as a bug; "1.1003 (≤ 1.10)" does not.
pub fn sig_against(x: f64, limit: f64) -> String {
    let base = sig(x);
    if base != sig(limit) || x == limit || !x.is_finite() {
        return base;
    }
    let decimals = base.split_once('.').map_or(0, |(_, d)| d.len());
    (decimals + 1..=decimals + 6)
        .map(|d| (format!("{x:.d$}"), format!("{limit:.d$}")))
        .find(|(v, l)| v != l)
        .map_or(base, |(v, _)| v)
}

fn num(x: Option<f64>, decimals: usize) -> String {
    x.filter(|v| v.is_finite())
        .map_or("-".into(), |v| format!("{v:.decimals$}"))
}

fn mib(kib: Option<f64>) -> String {
    num(kib.map(|k| k / 1024.0), 1)
}

fn line(r: &Row) -> String {
    let policy = r.policy.map_or("-".into(), Policy::label);
    let rss = match r.mode {
        Mode::MultiProcess => format!(
            "agent {}/{} plant {} coord {}",
            mib(r.agent_rss_mean_kib),
            mib(r.agent_rss_max_kib),
            mib(r.plant_rss_kib),
            mib(r.coordinator_rss_kib)
        ),
        _ => format!("max {}", mib(r.max_rss_kib)),
    };
    let failed = if r.failed > 0 {
        format!("  ({} failed)", r.failed)
    } else {
        String::new()
    };
    format!(
        "{:<13} {:>4}  {:<18} {:>10} {:>9} {:>6}  {:<36} {:>7} {:>8} {:>7}{failed}",
        r.mode.name(),
        r.agents,
        policy,
        num(r.us_per_step, 1),
        r.realtime_factor.map_or("-".into(), |f| format!("{}×", sig(f))),
        num(r.cores, 2),
        rss,
        num(r.floor_ratio, 2),
        num(r.socket_floor_ratio, 2),
        num(Some(r.other_cores_mean), 2),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_over_its_limit_is_printed_apart_from_it() {
        assert_eq!(sig_against(1.1003, 1.1), "1.1003");
        assert_eq!(sig_against(1.0996, 1.1), "1.0996");
        assert_eq!(sig_against(30.04, 30.0), "30.04");
        // Apart already, or equal: three significant digits as everywhere else.
        assert_eq!(sig_against(1.56, 1.3), "1.56");
        assert_eq!(sig_against(1.1, 1.1), "1.10");
        assert_eq!(sig_against(f64::NAN, 1.1), "-");
    }
}

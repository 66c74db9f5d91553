//! The measurements of one N: the in-process runs, then the multi-process runs and their
//! floors under each policy, interleaved round by round.

use std::path::Path;

use super::measure::{self, Case, Sample};
use super::plan::{Plan, Rounds};
use super::{Measurement, Mode};
use crate::policy::{self, Policy};
use crate::Failure;

/// Measures every mode of `p` for `case` under the main policy `main` (and the sweeps'),
/// appending each measurement with something in it to `results`. An interruption stops it
/// (the error) after what was measured is appended.
pub fn measure(
    p: &Plan,
    case: &Case,
    main: Policy,
    scratch: &Path,
    results: &mut Vec<Measurement>,
) -> Result<(), Failure> {
    if p.modes.contains(&Mode::InProcess) {
        let mut m = Measurement::new(Mode::InProcess, case.agents, None, None, true);
        let mut rounds = Rounds::new(p);
        let mut res = Ok(());
        while rounds.more() && res.is_ok() {
            res = record(&mut m, measure::in_process(case));
            rounds.end(m.samples.last().map_or(f64::NAN, |s| s.wall_s));
        }
        results.push(m);
        res?;
    }
    let mut per: Vec<PolicyRuns> = policies(p, case.agents, main)
        .into_iter()
        .map(|pol| PolicyRuns::new(p, case, pol, main))
        .collect();
    // Interleaved round by round, so a change of load during the measurement hits every
    // policy and both modes alike.
    let mut rounds = Rounds::new(p);
    let mut res = Ok(());
    while rounds.more() && res.is_ok() {
        res = per.iter_mut().try_for_each(|r| r.round(p, case, scratch));
        let slowest = per
            .iter()
            .flat_map(PolicyRuns::samples)
            .map(|s| s.wall_s)
            .fold(f64::NAN, f64::max);
        rounds.end(slowest);
    }
    for r in per {
        let measured = [Some(r.floor), Some(r.multi), r.socket].into_iter().flatten();
        results.extend(measured.filter(|m| !m.samples.is_empty() || !m.failures.is_empty()));
    }
    res
}

/// The main policy, then with `--policy-sweep` every placement × wait, then the main placement
/// spinning for each `--spin-sweep` budget; each once.
fn policies(p: &Plan, n: usize, main: Policy) -> Vec<Policy> {
    let mut candidates = vec![main];
    if p.sweep {
        let spin_us = match main.wait {
            policy::Wait::Spin(us) => us,
            policy::Wait::Block => crate::policy::auto_spin_us(n, p.cpus.max(2)),
        };
        candidates.extend(Policy::all(spin_us));
    }
    candidates.extend(p.spin_sweep.iter().map(|&us| main.with_wait(policy::Wait::Spin(us))));
    let mut policies: Vec<Policy> = Vec::new();
    for q in candidates {
        if !policies.contains(&q) {
            policies.push(q);
        }
    }
    policies
}

/// The measurements of one policy: the floor, the multi-process run, the stock-iceoryx2 floor
/// (main policy only), and the broadcast rate the floors carry.
struct PolicyRuns {
    floor: Measurement,
    multi: Measurement,
    socket: Option<Measurement>,
    broadcast_every: u64,
}

impl PolicyRuns {
    fn new(p: &Plan, case: &Case, pol: Policy, main: Policy) -> Self {
        let m = |mode| Measurement::new(mode, case.agents, Some(case.agents_per_process), Some(pol), pol == main);
        Self {
            floor: m(Mode::Floor),
            multi: m(Mode::MultiProcess),
            socket: (pol == main && p.modes.contains(&Mode::FloorSocket)).then(|| m(Mode::FloorSocket)),
            broadcast_every: 0,
        }
    }

    fn samples(&self) -> impl Iterator<Item = &Sample> {
        let socket = self.socket.iter().flat_map(|m| &m.samples);
        self.floor.samples.iter().chain(&self.multi.samples).chain(socket)
    }

    /// One run of each measured mode. The multi-process run goes first: the floor then
    /// carries as many broadcasts per step as it really had (none if it is not measured).
    fn round(&mut self, p: &Plan, case: &Case, scratch: &Path) -> Result<(), Failure> {
        let Some(pol) = self.multi.policy else {
            return Ok(());
        };
        if p.modes.contains(&Mode::MultiProcess) {
            let res = record(&mut self.multi, measure::multi_process(case, pol, scratch));
            if let Some(s) = self.multi.samples.last() {
                let received = s.broadcast_samples.unwrap_or(0);
                self.broadcast_every = measure::broadcast_every(case.agents, case.steps, received);
            }
            res?;
        }
        let floor = Some(&mut self.floor).filter(|_| p.modes.contains(&Mode::Floor));
        for m in [floor, self.socket.as_mut()].into_iter().flatten() {
            record(m, measure::floor(case, pol, self.broadcast_every, m.mode, scratch))?;
        }
        Ok(())
    }
}

/// Adds a run's result to `m` and logs it; a failed run is recorded and the bench goes on, an
/// interruption stops it (returned as the error).
fn record(m: &mut Measurement, r: Result<Sample, Failure>) -> Result<(), Failure> {
    let policy = m.policy.map(|p| p.label()).unwrap_or_else(|| "-".into());
    match r {
        Ok(s) => {
            // Too short a run for /proc/stat to tell (NaN): say so, not "NaN".
            let others = if s.other_cores.is_finite() {
                format!("{:.2} cores", s.other_cores)
            } else {
                "- (run too short to tell)".into()
            };
            eprintln!(
                "  {:<13} N = {:<4} {:<18} {:>10.1} µs/step  load {:.1}, other processes {others}",
                m.mode.name(),
                m.agents,
                policy,
                s.us_per_step,
                s.load1,
            );
            m.samples.push(s);
            Ok(())
        }
        Err(f) if f.is_interrupted() => Err(f),
        Err(f) => {
            let e = f.to_string();
            eprintln!("  {:<13} N = {:<4} {:<18} FAILED: {e}", m.mode.name(), m.agents, policy);
            m.failures.push(e);
            Ok(())
        }
    }
}

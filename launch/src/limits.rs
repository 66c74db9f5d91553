//! What a multi-process run needs from the machine beyond CPU time — memory and open files —
//! checked before anything is spawned or written, so that a swarm too large for this machine
//! is refused in one line instead of failing minutes later (the kernel's OOM killer, or
//! iceoryx2's `InternalFailure` when a process runs out of descriptors).

use dstc_core::scenario::Graph;

use crate::outdir;
use crate::Failure;

/// Memory of a multi-process run per UAV, an upper bound from measurements on 2 CPUs (peak RSS
/// summed over the processes, shared pages counted in each): 1.1–2.7 MiB per hosted agent by
/// its graph's degree, plus 0.5 MiB in the coordinator for the agent's broadcast service.
const RUN_BYTES_PER_UAV: u64 = 7 << 19; // 3.5 MiB
/// The plant, the coordinator's and the agent processes' own footprint.
const RUN_BYTES_BASE: u64 = 256 << 20;

/// Refuses, before anything is spawned or written, a multi-process run whose processes would
/// not fit in the memory still available (the kernel would kill one of them mid-run).
pub fn check_memory(agents: usize, runs: usize, available: Option<u64>) -> Result<(), Failure> {
    let one = RUN_BYTES_BASE.saturating_add((agents as u64).saturating_mul(RUN_BYTES_PER_UAV));
    let need = one.saturating_mul(runs.max(1) as u64);
    let whose = if runs > 1 {
        format!("the processes of {runs} runs at once (--jobs)")
    } else {
        "the processes".into()
    };
    match available {
        Some(avail) if need > avail => Err(Failure::input(format!(
            "--agents {agents}: {whose} would need about {} of memory (≈ 3.7 MB per UAV), only {} is available; \
             fly fewer UAVs, or use --in-process",
            outdir::human_bytes(need),
            outdir::human_bytes(avail)
        ))),
        _ => Ok(()),
    }
}

/// `MemAvailable` of /proc/meminfo, in bytes (None: unknown).
pub fn available_memory_bytes() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Files kept free in the coordinator beyond its estimate (at most a sixteenth of the limit).
const COORDINATOR_SPARE: u64 = 256;

/// Open files of the coordinator: ≈ 5 per UAV (the broadcast services it reads) and 2 per agent
/// process, measured at N = 100 and 1000 (731 and 5039 descriptors).
fn coordinator_files(n: usize, processes: u64) -> u64 {
    64 + 5 * n as u64 + 2 * processes
}

/// Open files of the agent process hosting `agents`: 9 per hosted agent (its node, its
/// broadcast service, its events) and 6 per neighbour it subscribes to, measured with 250
/// agents on a ring (5278 descriptors) and on the random graph of 1000 (10 498).
fn agent_process_files(graph: &Graph, agents: std::ops::Range<usize>) -> u64 {
    let links: usize = graph.neighbours[agents.clone()].iter().map(Vec::len).sum();
    32 + 9 * agents.len() as u64 + 6 * links as u64
}

/// The most files any agent process holds with `k` agents per process (consecutive ids).
fn busiest_agent_process(graph: &Graph, k: usize) -> u64 {
    let n = graph.n;
    (0..n)
        .step_by(k)
        .map(|first| agent_process_files(graph, first..(first + k).min(n)))
        .max()
        .unwrap_or(0)
}

/// `k` agents per process, checked against the open-files limit `limit` (None: unknown, no
/// check). With `auto` a process that would come near the limit hosts fewer agents (more
/// processes); a `k` given by hand is refused. The coordinator's share cannot be split: a
/// swarm whose coordinator would exceed the limit is refused either way.
pub fn fit_open_files(graph: &Graph, k: usize, auto: bool, limit: Option<u64>) -> Result<usize, Failure> {
    let Some(limit) = limit else { return Ok(k) };
    let n = graph.n;
    let mut k = k.max(1);
    if auto {
        // Leave a quarter for what the estimate does not see (log files, the runtime).
        while k > 1 && busiest_agent_process(graph, k) > limit / 4 * 3 {
            k = (k * 4 / 5).max(1);
        }
    } else {
        let busiest = busiest_agent_process(graph, k);
        if busiest > limit {
            return Err(Failure::input(format!(
                "--agents-per-process {k}: an agent process would hold about {busiest} open files (9 per \
                 agent and 6 per neighbour), more than this process limit of {limit} (ulimit -n); host \
                 fewer agents per process, or use auto"
            )));
        }
    }
    // Beyond the estimate (33 above the measured 31 + 5·N + 2·P), files kept free for what
    // start-up opens for a moment (a service's static config): at most a sixteenth of a small
    // limit (1024: 64), so that N = 128 still fits there.
    let processes = n.div_ceil(k) as u64;
    let spare = COORDINATOR_SPARE.min(limit / 16);
    let coordinator = coordinator_files(n, processes);
    if coordinator > limit.saturating_sub(spare) {
        let most = (limit.saturating_sub(spare + 64 + 2 * processes) / 5).max(1);
        return Err(Failure::input(format!(
            "--agents {n}: the coordinator would hold about {coordinator} open files (≈ 5 per UAV), \
             too many under this process limit of {limit} (ulimit -n); fly at most ≈ {most} UAVs \
             here, or raise the hard limit"
        )));
    }
    Ok(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize) -> Graph {
        use dstc_core::scenario::{Topology, TopologyKind};
        Topology {
            kind: TopologyKind::Ring,
            ..Topology::default()
        }
        .build(n, 0)
        .unwrap()
    }

    #[test]
    fn a_swarm_that_would_not_fit_in_memory_is_refused_in_one_line() {
        let gib = 1u64 << 30;
        // N = 1000 (≈ 3.9 GB) fits in 22 GiB; N = 10 000 (≈ 37 GB) does not.
        assert!(check_memory(1000, 1, Some(22 * gib)).is_ok());
        let Some(m) = crate::error::input_message(check_memory(10_000, 1, Some(22 * gib))) else {
            panic!("N = 10 000 should be refused in 22 GiB");
        };
        assert!(
            m.starts_with("--agents 10000: the processes would need about 37"),
            "{m}"
        );
        assert!(m.contains("23.6 GB is available") && !m.contains('\n'), "{m}");
        // `swarm compare` runs --jobs of them at once.
        let Some(m) = crate::error::input_message(check_memory(3000, 3, Some(22 * gib))) else {
            panic!("three runs of 3000 should not fit in 22 GiB");
        };
        assert!(m.contains("the processes of 3 runs at once (--jobs)"), "{m}");
        // Unknown memory: no refusal on a guess.
        assert!(check_memory(usize::MAX, 1, None).is_ok());
        assert!(available_memory_bytes().is_some_and(|b| b > 0));
    }

    #[test]
    fn agents_per_process_fit_the_open_files_limit_or_the_run_is_refused() {
        let ring = ring(1000);
        // 250 ring agents: 32 + 9·250 + 6·500 = 5282 files, as measured (5278).
        assert_eq!(busiest_agent_process(&ring, 250), 5282);
        assert_eq!(fit_open_files(&ring, 250, true, Some(20_000)).ok(), Some(250));
        assert_eq!(fit_open_files(&ring, 250, true, None).ok(), Some(250));
        // A tighter limit: auto hosts fewer agents per process.
        assert_eq!(fit_open_files(&ring, 250, true, Some(6000)).ok(), Some(200));
        // By hand: refused, naming the flag.
        let Some(m) = crate::error::input_message(fit_open_files(&ring, 250, false, Some(5000))) else {
            panic!("K = 250 should not fit 5000 files");
        };
        assert!(
            m.starts_with("--agents-per-process 250: an agent process would hold about 5282"),
            "{m}"
        );
        // The coordinator cannot be split: refused, with the largest N that would fit.
        let Some(m) = crate::error::input_message(fit_open_files(&ring, 250, true, Some(4000))) else {
            panic!("N = 1000 should not fit a coordinator limit of 4000");
        };
        assert!(m.starts_with("--agents 1000: the coordinator would hold about"), "{m}");
        assert!(m.contains("fly at most ≈ 73") && !m.contains('\n'), "{m}");
    }

    #[test]
    fn one_process_per_uav_fits_the_common_limit_of_1024() {
        // Above 128 UAVs auto groups them; up to it every agent is its own process.
        assert_eq!(fit_open_files(&ring(128), 1, true, Some(1024)).ok(), Some(1));
    }
}

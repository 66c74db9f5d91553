//! Where the numbers were measured: the CPUs, the kernel, the load and the wake-up cost at the
//! start and at the end of a bench.

use serde::Serialize;

use super::switch::{self, SwitchCost};

/// Where the numbers were measured.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// CPUs this process may run on (sched_getaffinity).
    pub cpus: usize,
    pub cpu_model: String,
    pub kernel: String,
    /// `/proc/loadavg` 1, 5 and 15 min at the start and at the end.
    pub load_start: [f64; 3],
    pub load_end: [f64; 3],
    pub started_unix_s: f64,
    pub finished_unix_s: f64,
    /// µs per process-to-process round trip over pipes, at the start and at the end: the
    /// machine's wake-up cost, which every step pays many times.
    pub switch_start: SwitchCost,
    pub switch_end: Option<SwitchCost>,
}

fn allowed() -> Vec<usize> {
    dstc_node::allowed_cpus().unwrap_or_default()
}

fn loadavg() -> [f64; 3] {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = text.split_whitespace().map(|x| x.parse::<f64>().unwrap_or(f64::NAN));
    [(); 3].map(|_| v.next().unwrap_or(f64::NAN))
}

impl Machine {
    pub fn probe(cpus: usize) -> Self {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, m)| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown CPU".into());
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|k| k.trim().to_string())
            .unwrap_or_else(|_| "unknown".into());
        Self {
            cpus,
            cpu_model,
            kernel,
            load_start: loadavg(),
            load_end: [f64::NAN; 3],
            started_unix_s: dstc_node::unix_s(),
            finished_unix_s: 0.0,
            switch_start: switch::probe(&allowed()),
            switch_end: None,
        }
    }

    pub fn finish(mut self) -> Self {
        self.load_end = loadavg();
        self.finished_unix_s = dstc_node::unix_s();
        self.switch_end = Some(switch::probe(&allowed()));
        self
    }
}

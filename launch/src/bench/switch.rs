//! The machine's cost of one wake-up between processes: a one-byte ping-pong over pipes with a
//! child process, both on one CPU and on two. Every step of the multi-process run and of the
//! floor is a chain of such wake-ups, so this number tells whether a slow day is the code or the
//! machine (the same VM has measured 3× apart on different days; docs/BENCHMARKS.md).

use std::io::{Read, Write};
use std::process::Command;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::child::{Child, Output};
use crate::{Failure, ResultExt};

/// Round trips per probe: ≈ 0.1–0.4 s on a VM.
const ROUND_TRIPS: u32 = 20_000;

/// µs per round trip (two wake-ups, two context switches).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SwitchCost {
    /// Both processes pinned to the first allowed CPU.
    pub same_cpu_us: f64,
    /// The parent on the first allowed CPU, the child on the second (None with one CPU).
    pub across_cpus_us: Option<f64>,
}

/// Measures both; a probe that fails (no pipe, no child) reports NaN rather than stopping the
/// bench.
pub fn probe(cpus: &[usize]) -> SwitchCost {
    let one = |child_cpu: usize| round_trip_us(cpus[0], child_cpu).unwrap_or(f64::NAN);
    match cpus {
        [] => SwitchCost {
            same_cpu_us: f64::NAN,
            across_cpus_us: None,
        },
        [_] => SwitchCost {
            same_cpu_us: one(cpus[0]),
            across_cpus_us: None,
        },
        [_, second, ..] => SwitchCost {
            same_cpu_us: one(cpus[0]),
            across_cpus_us: Some(one(*second)),
        },
    }
}

/// How long stopping the probe child (on drop) gives it between SIGTERM and SIGKILL.
const PROBE_GRACE: Duration = Duration::from_secs(2);

/// The parent side, in a thread of its own so that pinning it leaves the bench's other threads
/// (and the children they spawn) unpinned.
fn round_trip_us(parent_cpu: usize, child_cpu: usize) -> Result<f64, Failure> {
    std::thread::scope(|s| {
        s.spawn(|| -> Result<f64, Failure> {
            dstc_node::pin_to_cpu(parent_cpu)
                .run_context(|| format!("pinning the wake-up probe to CPU {parent_cpu}"))?;
            let mut cmd = Command::new(std::env::current_exe().run_context(|| "cannot locate swarm")?);
            cmd.args(["bench", "--switch-probe-child", "--probe-cpu", &child_cpu.to_string()]);
            // Dropped after its pipes: EOF on its stdin ends the child, and the drop stops one
            // that misbehaved and reaps it.
            let mut child = Child::spawn(cmd, "the wake-up probe", Output::Pipes, PROBE_GRACE)?;
            let (mut to, mut from) = child
                .take_pipes()
                .ok_or_else(|| Failure::run("no pipe to the wake-up probe"))?;
            let mut b = [0u8; 1];
            let mut ping = || to.write_all(&b).and_then(|()| from.read_exact(&mut b));
            // Warm-up: the child is exec'd and pinned once it answers.
            for _ in 0..200 {
                ping().run_context(|| "the wake-up probe's warm-up")?;
            }
            let t0 = Instant::now();
            for _ in 0..ROUND_TRIPS {
                ping().run_context(|| "the wake-up probe's round trips")?;
            }
            Ok(t0.elapsed().as_secs_f64() * 1e6 / ROUND_TRIPS as f64)
        })
        .join()
        .unwrap_or_else(|_| Err(Failure::run("the wake-up probe's thread panicked")))
    })
}

/// `swarm bench --switch-probe-child --probe-cpu C`: pins itself to C and echoes every byte of
/// stdin to stdout until EOF.
pub fn child(cpu: Option<usize>) -> Result<(), Failure> {
    if let Some(c) = cpu {
        dstc_node::pin_to_cpu(c).run_context(|| format!("pinning the wake-up probe to CPU {c}"))?;
    }
    let (mut i, mut o) = (std::io::stdin().lock(), std::io::stdout().lock());
    let mut b = [0u8; 1];
    while i.read_exact(&mut b).is_ok() {
        if o.write_all(&b).and_then(|_| o.flush()).is_err() {
            break;
        }
    }
    Ok(())
}

//! The machine's cost of one wake-up between processes: a one-byte ping-pong over pipes with a
//! child process, both on one CPU and on two. Every step of the multi-process run and of the
//! floor is a chain of such wake-ups, so this number tells whether a slow day is the code or the
//! machine (the same VM has measured 3× apart on different days; docs/BENCHMARKS.md).

use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::ResultExt;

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

/// The parent side, in a thread of its own so that pinning it leaves the bench's other threads
/// (and the children they spawn) unpinned.
fn round_trip_us(parent_cpu: usize, child_cpu: usize) -> std::io::Result<f64> {
    std::thread::scope(|s| {
        s.spawn(|| -> std::io::Result<f64> {
            dstc_node::pin_to_cpu(parent_cpu)?;
            let mut child = Command::new(std::env::current_exe()?)
                .args(["bench", "--switch-probe-child", "--probe-cpu", &child_cpu.to_string()])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()?;
            let res = (|| {
                let (Some(mut to), Some(mut from)) = (child.stdin.take(), child.stdout.take()) else {
                    return Err(std::io::Error::other("no pipe to the probe child"));
                };
                let mut b = [0u8; 1];
                // Warm-up: the child is exec'd and pinned once it answers.
                for _ in 0..200 {
                    to.write_all(&b)?;
                    from.read_exact(&mut b)?;
                }
                let t0 = Instant::now();
                for _ in 0..ROUND_TRIPS {
                    to.write_all(&b)?;
                    from.read_exact(&mut b)?;
                }
                Ok(t0.elapsed().as_secs_f64() * 1e6 / ROUND_TRIPS as f64)
            })();
            // EOF on its stdin ends the child; a child that misbehaved is killed.
            let deadline = Instant::now() + Duration::from_secs(2);
            while child.try_wait()?.is_none() {
                if Instant::now() > deadline {
                    let _ = child.kill();
                    let _ = child.wait();
                    break;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            res
        })
        .join()
        .unwrap_or_else(|_| Err(std::io::Error::other("probe thread panicked")))
    })
}

/// `swarm bench --switch-probe-child --probe-cpu C`: pins itself to C and echoes every byte of
/// stdin to stdout until EOF.
pub fn child(cpu: Option<usize>) -> Result<(), crate::Failure> {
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

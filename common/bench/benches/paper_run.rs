//! The in-process paper run (3 UAVs, 6000 RK4 steps), compute only — no file output.
//! Target (issue 2): ≤ 30 ms on the 2-core reference machine.

use criterion::{criterion_group, criterion_main, Criterion};

use dstc_core::scenario::Scenario;
use dstc_core::sim::NullSink;
use dstc_protocol::run_in_process;

fn paper_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_run_30s");
    g.sample_size(20);
    for mech in ["dstcm", "periodic"] {
        let r = Scenario {
            mechanism: mech.parse().expect("a mechanism name"),
            ..Scenario::default()
        }
        .resolve()
        .expect("paper scenario");
        g.bench_function(mech, |b| {
            b.iter(|| run_in_process(&r, &[], &mut NullSink, |_| {}).expect("run"));
        });
    }
    g.finish();
}

criterion_group!(benches, paper_run);
criterion_main!(benches);

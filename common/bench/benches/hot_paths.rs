//! Criterion benchmarks of the per-step hot paths: the plant (derivative, RK4), the agent step
//! per mechanism (release, sense, act; warm, and DSTCM on cold caches as in a run with many
//! agent processes per core), the triggers alone, the IT2 fuzzy basis, and every wire
//! message encoded into a sample loaned from a real iceoryx2 service, sent, received and
//! decoded, and one row of `trajectory.csv`. `cargo bench -p dstc-bench --bench hot_paths` (≈ 30 s once built).
//!
//! The agent step replays the paper run: UAV 1's recorded states, and its neighbours'
//! broadcasts pushed into its `Inbox` at the steps they were sent, so every call does the work
//! of the real closed loop (boundaries advancing, triggers firing as in the run).

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, BenchmarkId, Criterion};

use dstc_core::control::{AgentController, Broadcast, Commands, Inbox, NeighbourValues, Telemetry};
use dstc_core::fuzzy::It2Basis;
use dstc_core::model::{derivative, rk4_step, Controls, UavState};
use dstc_core::scenario::{Resolved, Scenario};
use dstc_core::sim::{Plant, Trace};
use dstc_core::trigger::{Context, Registry};
use dstc_protocol::msg::{self, AgentMsg, Command, ControlMsg, ControlsMsg, Expect, Header, StatesKind, StatesMsg};
use dstc_protocol::run_in_process;
use dstc_rundir::output::TrajectoryWriter;
use dstc_transport::{Endpoint, Role, Topic, TransportConfig};
use nalgebra::Vector3;

const MECHANISMS: [&str; 5] = ["dstcm", "detcm", "setcm", "periodic", "none"];

/// Short runs: each benchmark is well under 10 µs, so 0.7 s of samples is plenty.
fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(250))
        .measurement_time(Duration::from_millis(700))
        .sample_size(20)
}

fn paper(mechanism: &str) -> Resolved {
    Scenario {
        mechanism: mechanism.parse().expect("a mechanism name"),
        ..Scenario::default()
    }
    .resolve()
    .expect("the paper scenario resolves")
}

/// A recorded paper run seen from UAV 1: its state and commands per step, and per step the
/// broadcasts its neighbours sent then.
struct Replay {
    r: Resolved,
    states: Vec<UavState>,
    commands: Vec<Commands>,
    inbound: Vec<Vec<Broadcast>>,
    telemetry: Telemetry,
}

impl Replay {
    fn record(mechanism: &str) -> Self {
        let r = paper(mechanism);
        let mut trace = Trace::new(&r);
        run_in_process(&r, &[], &mut trace, |_| {}).expect("the paper run completes");
        let s = &r.scenario;
        let states: Vec<UavState> = trace.rows.iter().filter(|row| row.1 == 1).map(|row| row.2).collect();
        let telemetry = trace
            .rows
            .iter()
            .find(|row| row.1 == 1 && row.0 == 1000)
            .map(|row| row.3)
            .unwrap_or_default();
        let commands = (0..states.len()).map(|k| s.commands.at(k as f64 * s.dt)).collect();
        let nb: Vec<u32> = r.graph.neighbours[0].iter().map(|n| n.0).collect();
        let mut inbound = vec![Vec::new(); states.len()];
        for b in trace.broadcasts.iter().filter(|b| nb.contains(&b.uav)) {
            if let Some(v) = inbound.get_mut(b.step as usize) {
                v.push(*b);
            }
        }
        Self {
            r,
            states,
            commands,
            inbound,
            telemetry,
        }
    }

    fn controller(&self) -> (AgentController, NeighbourValues, Inbox) {
        let s = &self.r.scenario;
        let nb = &self.r.graph.neighbours[0];
        (
            AgentController::new(
                1,
                s.controller,
                s.airframe,
                &self.r.mechanism,
                s.dt,
                self.r.graph.lambda_max,
            ),
            NeighbourValues::new(nb),
            Inbox::new(
                s.comm_delay_steps,
                4 * (nb.len() + 1) * (s.comm_delay_steps as usize + 1),
            ),
        )
    }
}

fn plant(c: &mut Criterion) {
    let rp = Replay::record("dstcm");
    let s = &rp.r.scenario;
    let p = s.airframe;
    let j = p.inertia();
    let j_inv = j.try_inverse().expect("J is invertible");
    let body = dstc_core::model::RigidBody::new(p);
    // A mid-flight state and the controls the agent computes for it.
    let k = 1000;
    let state = rp.states[k];
    let (mut ctl, nbv, _) = rp.controller();
    let _ = ctl.sense(k as u64, k as f64 * s.dt, &state, &rp.commands[k], &nbv);
    let (u, _) = ctl.act(&nbv);
    let zero = Vector3::zeros();
    let mut g = c.benchmark_group("plant");
    g.bench_function("derivative", |b| {
        b.iter(|| derivative(&p, &j, &j_inv, black_box(&state), black_box(&u), &zero, &zero))
    });
    // With the disturbances of the paper's disturbed UAV (2), evaluated at the four stages.
    let dist: Vec<_> = s.disturbances.iter().filter(|d| d.uav == 2).cloned().collect();
    g.bench_function("rk4_step", |b| {
        b.iter(|| rk4_step(&body, black_box(&state), black_box(&u), &dist, 19.0, s.dt))
    });
    // The plant step of the whole paper swarm (3 UAVs, with the scenario's disturbances).
    let sw = Plant::new(&rp.r);
    let controls = vec![u; s.agents];
    g.bench_function("plant_step_3_uavs", |b| {
        b.iter_batched_ref(
            || sw.clone(),
            |pl| pl.step(black_box(1000), &controls),
            criterion::BatchSize::SmallInput,
        )
    });
    g.finish();
}

fn agent(c: &mut Criterion) {
    let mut g = c.benchmark_group("agent_step");
    for mech in MECHANISMS {
        let rp = Replay::record(mech);
        let dt = rp.r.scenario.dt;
        let fresh = rp.controller();
        let (mut ctl, mut nbv, mut inbox) = fresh.clone();
        let mut k = 0usize;
        g.bench_function(BenchmarkId::from_parameter(mech), |b| {
            b.iter(|| {
                if k == rp.states.len() {
                    (ctl, nbv, inbox) = fresh.clone();
                    k = 0;
                }
                inbox.release(k as u64, &mut nbv);
                let out = ctl.sense(k as u64, k as f64 * dt, &rp.states[k], &rp.commands[k], &nbv);
                let (u, tel) = ctl.act(&nbv);
                for bc in &rp.inbound[k] {
                    inbox.push(*bc);
                }
                k += 1;
                black_box((out, u, tel))
            })
        });
    }
    g.finish();
}

fn triggers(c: &mut Criterion) {
    let s = Scenario::default();
    let dt = s.dt;
    // A decaying oscillation like a transformed error, precomputed so only the rule is timed.
    let xs: Vec<f64> = (0..6000)
        .map(|k| (-(k as f64) * dt).exp() * (7.0 * k as f64 * dt).sin())
        .collect();
    let mut g = c.benchmark_group("trigger_evaluate");
    for mech in MECHANISMS {
        let entry = Registry::builtin().get(mech).expect("a built-in");
        let fresh = entry
            .build(s.param_source(mech))
            .expect("the paper's parameters")
            .trigger(0, dt);
        let mut t = fresh.clone();
        let mut k = 0usize;
        g.bench_function(BenchmarkId::from_parameter(mech), |b| {
            b.iter(|| {
                if k == xs.len() {
                    t = fresh.clone();
                    k = 0;
                }
                let x = xs[k];
                // M as in §9.6: a constant plus a term in |x|.
                let bound = || 2.0 + 0.5 * x.abs();
                let o = t.evaluate(Context::new(k as u64, k as f64 * dt, dt, 0, black_box(x), &bound));
                k += 1;
                o
            })
        });
    }
    g.finish();
}

fn fuzzy(c: &mut Criterion) {
    let f = It2Basis::default().system();
    let mut g = c.benchmark_group("it2");
    g.bench_function("basis", |b| b.iter(|| f.basis(black_box(0.3), black_box(-0.7))));
    g.bench_function("norm_sq", |b| b.iter(|| f.norm_sq(black_box(0.3), black_box(-0.7))));
    g.finish();
}

/// A unique run id per process (and per call), so parallel benches never share a service.
fn run_id(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("hp{}-{nanos:x}-{tag}", std::process::id())
}

/// One endpoint that publishes and subscribes `topic`, so a bench iteration is loan → encode →
/// send → receive → decode on real shared memory (no wake-up: that is the floor's business).
fn loopback(
    agents: usize,
    tag: &str,
    topic: Topic,
) -> (Endpoint, dstc_transport::Publisher, dstc_transport::Subscriber, Expect) {
    let mut cfg = TransportConfig::new(run_id(tag), agents);
    // Ctrl-C must stop the bench (nothing here ever waits to see the flag).
    cfg.handle_signals = false;
    let ex = Expect {
        run: msg::run_tag(&cfg.run_id, &[]),
        agents: agents as u32,
    };
    let ep = Endpoint::open(&cfg, Role::Coordinator).expect("endpoint");
    let sub = ep.subscriber(topic).expect("subscriber");
    let publ = ep.publisher(topic).expect("publisher");
    (ep, publ, sub, ex)
}

type Group<'a> = BenchmarkGroup<'a, WallTime>;

/// Benches `id` in `g` (`msg_ipc/<id>`, as a plain name would be): one message `encode`d into a sample of the topic's maximum size (as
/// the roles loan it), sent, received and `decode`d.
fn round_trip<T, E>(
    g: &mut Group<'_>,
    id: BenchmarkId,
    (publ, sub): (&mut dstc_transport::Publisher, &mut dstc_transport::Subscriber),
    encode: impl Fn(&mut [u8]) -> Result<usize, E>,
    decode: impl Fn(&[u8]) -> Option<T>,
) where
    E: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
{
    let cap = publ.max_len();
    g.bench_function(id, |b| {
        b.iter(|| {
            publ.send_with(cap, &encode).expect("send");
            let mut got = None;
            sub.drain(|bytes| got = decode(bytes)).expect("drain");
            got.expect("received")
        })
    });
}

/// The coordinator's step release.
fn ipc_control(g: &mut Group<'_>) {
    let (_ep, mut publ, mut sub, ex) = loopback(3, "ctl", Topic::Control);
    let m = ControlMsg {
        header: Header {
            run: ex.run,
            step: 1000,
            sender: msg::COORDINATOR,
        },
        command: Command::Step { last: false },
    };
    round_trip(
        g,
        BenchmarkId::from_parameter("control"),
        (&mut publ, &mut sub),
        |buf| m.encode(buf),
        |bytes| ControlMsg::decode(bytes, &ex).ok(),
    );
}

/// One agent's broadcast of its four channels.
fn ipc_broadcast(g: &mut Group<'_>) {
    let (_ep, mut publ, mut sub, ex) = loopback(3, "bc", Topic::BroadcastFrom(2));
    let m = AgentMsg::broadcast(
        ex.run,
        &Broadcast {
            uav: 2,
            step: 1000,
            mask: 0x0f,
            values: [0.1, -0.2, 0.3, -0.4],
            command: None,
        },
    );
    round_trip(
        g,
        BenchmarkId::from_parameter("broadcast"),
        (&mut publ, &mut sub),
        |buf| m.encode(buf),
        |bytes| AgentMsg::decode(bytes, &ex).ok(),
    );
}

/// One agent's controls with its telemetry.
fn ipc_controls(g: &mut Group<'_>, telemetry: Telemetry) {
    let (_ep, mut publ, mut sub, ex) = loopback(3, "cs", Topic::Controls);
    let m = ControlsMsg {
        header: Header {
            run: ex.run,
            step: 1000,
            sender: 1,
        },
        controls: Controls {
            thrust_n: 12.5,
            surfaces_rad: Vector3::new(0.01, -0.02, 0.003),
        },
        telemetry,
        violation: None,
    };
    round_trip(
        g,
        BenchmarkId::from_parameter("controls"),
        (&mut publ, &mut sub),
        |buf| m.encode(buf),
        |bytes| ControlsMsg::decode(bytes, &ex).ok(),
    );
}

/// The plant's states of `n` UAVs; the reader does what one agent does with the sample:
/// check the header, decode its own state.
fn ipc_states(g: &mut Group<'_>, n: usize, state: UavState) {
    let (_ep, mut publ, mut sub, ex) = loopback(n, &format!("st{n}"), Topic::States);
    let states = vec![state; n];
    round_trip(
        g,
        BenchmarkId::new("states", n),
        (&mut publ, &mut sub),
        |buf| StatesMsg::encode(ex.run, 1000, StatesKind::States, &states, &[], &[], buf),
        |bytes| {
            StatesMsg::head(bytes, &ex)
                .and_then(|_| StatesMsg::state_of(bytes, &ex, n as u32))
                .ok()
        },
    );
}

/// The codec alone, into a stack buffer of the controls topic's sample size: what the
/// transport adds is the difference to msg_ipc/controls.
fn codec(c: &mut Criterion, telemetry: Telemetry) {
    let mut g = c.benchmark_group("msg_codec");
    let ex = Expect { run: 7, agents: 3 };
    let m = ControlsMsg {
        header: Header {
            run: 7,
            step: 1000,
            sender: 1,
        },
        controls: Controls::default(),
        telemetry,
        violation: None,
    };
    let mut buf = [0u8; 4096];
    g.bench_function("controls", |b| {
        b.iter(|| {
            let len = m.encode(&mut buf).expect("encode");
            ControlsMsg::decode(black_box(&buf[..len]), &ex).expect("decode")
        })
    });
    g.finish();
}

/// Every wire message through a real iceoryx2 service (`msg_ipc`), and the codec alone.
fn messages(c: &mut Criterion) {
    let rp = Replay::record("dstcm");
    let mut g = c.benchmark_group("msg_ipc");
    ipc_control(&mut g);
    ipc_broadcast(&mut g);
    ipc_controls(&mut g, rp.telemetry);
    for n in [3usize, 100] {
        ipc_states(&mut g, n, rp.states[1000]);
    }
    g.finish();
    codec(c, rp.telemetry);
}

/// One row of `trajectory.csv` (≈ 50 shortest round-trip floats and the state hash), written
/// through the writer's buffer to /dev/null: the plant's formatting cost per UAV and step.
fn output(c: &mut Criterion) {
    let rp = Replay::record("dstcm");
    let mut w = TrajectoryWriter::create(std::path::Path::new("/dev/null"), rp.r.scenario.dt).expect("/dev/null");
    let (state, u) = (rp.states[1000], Controls::default());
    let mut k = 0u64;
    c.benchmark_group("output").bench_function("trajectory_row", |b| {
        b.iter(|| {
            k += 1;
            w.row(k, 1, black_box(&state), black_box(&rp.telemetry), &u)
                .expect("row")
        })
    });
}

/// The agent step as one of 50 agent processes per core meets it: its data comes back from L3.
/// 64 controllers, each in its own allocation, step round-robin, and before every timed step a
/// 4 MiB buffer (twice the VM's L2 per core) is read, untimed, evicting the last step's data.
/// Each call: inbox release, sense, act, and the control message encoded into a buffer.
fn agent_cold(c: &mut Criterion) {
    const AGENTS: usize = 64;
    let rp = Replay::record("dstcm");
    let dt = rp.r.scenario.dt;
    let fresh = rp.controller();
    let mut agents: Vec<Box<(AgentController, NeighbourValues, Inbox)>> =
        (0..AGENTS).map(|_| Box::new(fresh.clone())).collect();
    let evict: Vec<u64> = (0..(4 << 20) / 8).map(|i| i as u64).collect();
    let mut buf = vec![0u8; 4096];
    let (mut i, mut k) = (0usize, 0usize);
    let mut g = c.benchmark_group("agent_step_cold");
    g.warm_up_time(Duration::from_millis(50))
        .measurement_time(Duration::from_millis(200))
        .sample_size(10);
    g.bench_function("dstcm", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let mut sum = 0u64;
                for x in evict.iter().step_by(8) {
                    sum = sum.wrapping_add(*x);
                }
                black_box(sum);
                if k == rp.states.len() {
                    agents.iter_mut().for_each(|a| **a = fresh.clone());
                    k = 0;
                }
                let a = &mut *agents[i];
                let (ctl, nbv, inbox) = (&mut a.0, &mut a.1, &mut a.2);
                let t0 = std::time::Instant::now();
                inbox.release(k as u64, nbv);
                let out = ctl.sense(k as u64, k as f64 * dt, &rp.states[k], &rp.commands[k], nbv);
                let (u, tel) = ctl.act(nbv);
                let m = ControlsMsg {
                    header: Header {
                        run: 7,
                        step: k as u64,
                        sender: 1,
                    },
                    controls: u,
                    telemetry: tel,
                    violation: None,
                };
                let len = m.encode(&mut buf).expect("encode");
                black_box((out.is_ok(), len));
                total += t0.elapsed();
                for bc in &rp.inbound[k] {
                    inbox.push(*bc);
                }
                i += 1;
                if i == AGENTS {
                    i = 0;
                    k += 1;
                }
            }
            total
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = config();
    targets = plant, agent, agent_cold, triggers, fuzzy, messages, output
}
criterion_main!(benches);

//! The launcher's part of a run: the pauses at which `swarm run --kill/--restart` kills and
//! starts agents.
//!
//! At a planned step boundary the coordinator holds the run: it publishes [`Paused`] (the step
//! and the agents that have left by then) on `<run-id>/launcher/paused` and wakes the launcher
//! (`<run-id>/launcher/wake/launcher`). The launcher kills and reaps the planned agents, starts
//! the restarted ones, publishes the step back on `<run-id>/launcher/go` and wakes the
//! coordinator (`<run-id>/launcher/wake/coordinator`). Two small pub-sub services and two
//! events of their own, sized for one sender and one reader, so a run without faults opens
//! none of them and the step's services keep their limits.
//!
//! Every wait is bounded and made of short slices. The coordinator ([`PauseLink::pause`])
//! fails naming the launcher if its `Go` does not come within the caller's deadline, or as
//! soon as the launcher is gone: its `go` publisher was dropped, or its node
//! (`<run-id>/launcher`) is dead. The launcher ([`LauncherLink::next_pause`]) waits at most
//! the caller's timeout, so its supervision sees child exits and Ctrl-C in between.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::{AllocationStrategy, BackpressureStrategy, PortFactory as _};

use crate::admin::list_dead_nodes_as;
use crate::error::TransportError;
use crate::flavor::{Flavor, Futex};
use crate::{signals, Endpoint, PortCounts, Role};

type Svc<F> = <F as Flavor>::Service;
type IoxPublisher<F> = iceoryx2::port::publisher::Publisher<Svc<F>, [u8], u64>;
type IoxSubscriber<F> = iceoryx2::port::subscriber::Subscriber<Svc<F>, [u8], u64>;
type IoxNotifier<F> = iceoryx2::port::notifier::Notifier<Svc<F>>;
type IoxListener<F> = iceoryx2::port::listener::Listener<Svc<F>>;
type PubSubFactory<F> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc<F>, [u8], u64>;
type EventFactory<F> = iceoryx2::service::port_factory::event::PortFactory<Svc<F>>;

/// The coordinator holds the run at the boundary of `step`; `dead` are the agents (1-based,
/// sorted) that have left the swarm by then, from which restarted agents start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paused {
    pub step: u64,
    pub dead: Vec<u32>,
}

impl Paused {
    /// `step` (u64 LE), the number of dead agents (u32 LE), their ids (u32 LE each).
    fn encode(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(12 + 4 * self.dead.len());
        v.extend_from_slice(&self.step.to_le_bytes());
        v.extend_from_slice(&(self.dead.len() as u32).to_le_bytes());
        for id in &self.dead {
            v.extend_from_slice(&id.to_le_bytes());
        }
        v
    }

    fn decode(b: &[u8]) -> Option<Self> {
        let step = u64::from_le_bytes(b.get(..8)?.try_into().ok()?);
        let count = u32::from_le_bytes(b.get(8..12)?.try_into().ok()?) as usize;
        let ids = b.get(12..)?;
        if ids.len() != 4 * count {
            return None;
        }
        let dead = ids
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Some(Self { step, dead })
    }

    /// Longest encoding in a run of `agents` UAVs.
    fn max_len(agents: usize) -> usize {
        12 + 4 * agents
    }
}

/// Why a pause did not end with the launcher's `Go`.
#[derive(Debug, thiserror::Error)]
pub enum PauseError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Nobody reads the pauses: the coordinator was not started by a launcher (`swarm run`).
    #[error("paused at step {step}: no launcher ({node}) listens on {service}")]
    NoLauncher { step: u64, node: String, service: String },
    /// The launcher dropped its end or its process died.
    #[error("paused at step {step}: the launcher ({node}) is gone")]
    LauncherGone { step: u64, node: String },
    /// The launcher is there but did not answer in time.
    #[error("paused at step {step}: no go from the launcher ({node}) within {waited:?}")]
    NoGo { step: u64, node: String, waited: Duration },
    /// SIGINT/SIGTERM while paused.
    #[error("interrupted while paused at step {step}")]
    Interrupted { step: u64 },
}

/// How long one wait of a pause lasts before the coordinator looks whether the launcher is
/// still there (a dead-node listing scans every node of the machine: not much more often).
const LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// The services of the pauses of one run, `<run-id>/launcher/<what>`.
fn service(run_id: &str, what: &str) -> String {
    format!("{run_id}/launcher/{what}")
}

/// One publisher, subscriber, notifier and listener: one end of the pause link.
struct Ports<F: Flavor> {
    /// Name of the service `send` publishes on.
    out_service: String,
    send: IoxPublisher<F>,
    /// Name of the service `recv` reads.
    in_service: String,
    recv: IoxSubscriber<F>,
    recv_factory: PubSubFactory<F>,
    notify: IoxNotifier<F>,
    listen: IoxListener<F>,
    handle_signals: bool,
}

/// Which way an end sends: its outgoing topic, incoming topic, the event it notifies and the
/// one it listens to.
struct Ends {
    send: &'static str,
    recv: &'static str,
    notify: &'static str,
    listen: &'static str,
}

const COORDINATOR_END: Ends = Ends {
    send: "paused",
    recv: "go",
    notify: "wake/launcher",
    listen: "wake/coordinator",
};
const LAUNCHER_END: Ends = Ends {
    send: "go",
    recv: "paused",
    notify: "wake/coordinator",
    listen: "wake/launcher",
};

fn port_error(service: &str, port: &'static str, e: impl std::fmt::Debug) -> TransportError {
    TransportError::PortCreate {
        service: service.to_string(),
        port,
        detail: format!("{e:?}"),
    }
}

/// Opens (creates) the pub-sub service `name` of the pauses: one sender and one reader (plus
/// the spare), `slack_steps` samples of buffer, no history, no overflow.
fn open_pubsub<F: Flavor>(ep: &Endpoint<F>, name: &str) -> Result<PubSubFactory<F>, TransportError> {
    let cfg = ep.config();
    let (spare, buffer) = (cfg.spare_ports, cfg.slack_steps.max(1));
    ep.open_service(name, |b| {
        b.publish_subscribe::<[u8]>()
            .user_header::<u64>()
            .max_publishers(1 + spare)
            .max_subscribers(1 + spare)
            .max_nodes(2 + spare)
            .subscriber_max_buffer_size(buffer)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(|e| format!("{e:?}"))
    })
}

/// Opens (creates) the event service `name` of the pauses: `EventId` 0 only.
fn open_event<F: Flavor>(ep: &Endpoint<F>, name: &str) -> Result<EventFactory<F>, TransportError> {
    let spare = ep.config().spare_ports;
    ep.open_service(name, |b| {
        b.event()
            .event_id_max_value(0)
            .max_listeners(1 + spare)
            .max_notifiers(1 + spare)
            .max_nodes(2 + spare)
            .open_or_create()
            .map_err(|e| format!("{e:?}"))
    })
}

/// A publisher on `service` of messages up to `max_len` bytes; a full reader buffer is retried
/// for at most `timeout`, then the send fails (as on the run's topics).
fn publisher<F: Flavor>(
    factory: &PubSubFactory<F>,
    service: &str,
    max_len: usize,
    timeout: Duration,
) -> Result<IoxPublisher<F>, TransportError> {
    let warn = service.to_string();
    factory
        .publisher_builder()
        .initial_max_slice_len(max_len)
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(2)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(move |info: &BackpressureInfo| {
            if info.retries == 0 {
                tracing::warn!(service = %warn, "reader's buffer full; retrying for at most {timeout:?}");
            }
            if info.elapsed_time < timeout {
                BackpressureAction::Retry
            } else {
                BackpressureAction::DiscardDataAndFail
            }
        })
        .create()
        .map_err(|e| port_error(service, "publisher", e))
}

impl<F: Flavor> Ports<F> {
    fn open(ep: &Endpoint<F>, ends: &Ends) -> Result<Self, TransportError> {
        let cfg = ep.config();
        let run = &cfg.run_id;
        let (out_service, in_service) = (service(run, ends.send), service(run, ends.recv));
        let (notify_service, listen_service) = (service(run, ends.notify), service(run, ends.listen));
        let send = publisher::<F>(
            &open_pubsub(ep, &out_service)?,
            &out_service,
            Paused::max_len(cfg.agents),
            cfg.send_timeout,
        )?;
        let recv_factory = open_pubsub(ep, &in_service)?;
        let recv = recv_factory
            .subscriber_builder()
            .buffer_size(cfg.slack_steps.max(1))
            .create()
            .map_err(|e| port_error(&in_service, "subscriber", e))?;
        let notify = open_event(ep, &notify_service)?
            .notifier_builder()
            .create()
            .map_err(|e| port_error(&notify_service, "notifier", e))?;
        let listen = open_event(ep, &listen_service)?
            .listener_builder()
            .create()
            .map_err(|e| port_error(&listen_service, "listener", e))?;
        let mut ports = Self {
            out_service,
            send,
            in_service,
            recv,
            recv_factory,
            notify,
            listen,
            handle_signals: cfg.handle_signals,
        };
        // A subscriber is connected only after its first receive (docs/transport.md).
        ports.drain(|_| {})?;
        Ok(ports)
    }

    /// Publishes `bytes` and wakes the other end; returns how many readers it reached.
    fn send(&mut self, bytes: &[u8]) -> Result<usize, TransportError> {
        let sample = self
            .send
            .loan_slice_uninit(bytes.len())
            .map_err(|e| TransportError::Loan {
                service: self.out_service.clone(),
                len: bytes.len(),
                detail: format!("{e:?}"),
            })?;
        let mut sample = sample.write_from_slice(bytes);
        *sample.user_header_mut() = bytes.len() as u64;
        let reached = sample.send().map_err(|e| TransportError::Send {
            service: self.out_service.clone(),
            detail: format!("{e:?}"),
        })?;
        self.notify.notify().map_err(|e| TransportError::Notify {
            service: self.out_service.clone(),
            detail: format!("{e:?}"),
        })?;
        Ok(reached)
    }

    /// Calls `f` with every message available now.
    fn drain(&mut self, mut f: impl FnMut(&[u8])) -> Result<(), TransportError> {
        loop {
            let sample = self.recv.receive().map_err(|e| TransportError::Receive {
                service: self.in_service.clone(),
                detail: format!("{e:?}"),
            })?;
            let Some(sample) = sample else { return Ok(()) };
            let payload = sample.payload();
            let len = usize::try_from(*sample.user_header())
                .unwrap_or(usize::MAX)
                .min(payload.len());
            f(&payload[..len]);
        }
    }

    /// Waits up to `timeout` for the other end's wake-up; false on a timeout or a signal that
    /// is not a termination request.
    fn wait(&mut self, timeout: Duration) -> Result<bool, TransportError> {
        let woken = match self.listen.timed_wait(|_| {}, timeout) {
            Ok(n) => n > 0,
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => false,
            Err(e) => {
                return Err(TransportError::Wait {
                    service: self.in_service.clone(),
                    detail: format!("timed_wait: {e:?}"),
                })
            }
        };
        Ok(woken)
    }

    /// The ports on the incoming topic: no sender once the other end dropped its own.
    fn incoming(&self) -> PortCounts {
        let d = self.recv_factory.dynamic_config();
        PortCounts {
            senders: d.number_of_publishers(),
            receivers: d.number_of_subscribers(),
        }
    }

    fn interrupted(&self) -> bool {
        self.handle_signals && signals::requested()
    }
}

/// The coordinator's end of the pauses: opened when the run has any.
pub struct PauseLink<F: Flavor = Futex> {
    ports: Ports<F>,
    run_id: String,
    launcher: String,
}

impl<F: Flavor> PauseLink<F> {
    /// Opens the coordinator's ports of the pause services (the launcher created them).
    pub fn open(ep: &Endpoint<F>) -> Result<Self, TransportError> {
        let run_id = ep.config().run_id.clone();
        Ok(Self {
            ports: Ports::open(ep, &COORDINATOR_END)?,
            launcher: format!("{run_id}/{}", Role::Launcher),
            run_id,
        })
    }

    /// Holds the run at `step`: tells the launcher which agents are `dead` and waits for its
    /// go for at most `timeout`.
    pub fn pause(&mut self, step: u64, dead: &[u32], timeout: Duration) -> Result<(), PauseError> {
        let node = self.launcher.clone();
        let mut msg = Paused {
            step,
            dead: dead.to_vec(),
        };
        msg.dead.sort_unstable();
        if self.ports.send(&msg.encode())? == 0 {
            return Err(PauseError::NoLauncher {
                step,
                node,
                service: self.ports.out_service.clone(),
            });
        }
        let start = Instant::now();
        loop {
            let mut go = false;
            self.ports
                .drain(|b| go |= <[u8; 8]>::try_from(b).ok().map(u64::from_le_bytes) == Some(step))?;
            if go {
                return Ok(());
            }
            if self.ports.interrupted() {
                return Err(PauseError::Interrupted { step });
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(PauseError::NoGo { step, node, waited });
            }
            if !self.ports.wait(LIVENESS_PERIOD.min(timeout - waited))? && self.launcher_gone()? {
                return Err(PauseError::LauncherGone { step, node });
            }
        }
    }

    /// The launcher dropped its `go` publisher, or its node is dead.
    fn launcher_gone(&self) -> Result<bool, TransportError> {
        Ok(self.ports.incoming().senders == 0 || list_dead_nodes_as::<F>(&self.run_id)?.contains(&self.launcher))
    }
}

/// The launcher's end of the pauses (its endpoint is [`Role::Launcher`]). Open it before the
/// coordinator starts: a pause nobody reads fails the run.
pub struct LauncherLink<F: Flavor = Futex> {
    ports: Ports<F>,
    /// Pauses read but not handed out yet (one wake-up may bring more than one).
    pending: VecDeque<Paused>,
}

impl<F: Flavor> LauncherLink<F> {
    /// Opens (creates) the pause services and the launcher's ports on them.
    pub fn open(ep: &Endpoint<F>) -> Result<Self, TransportError> {
        Ok(Self {
            ports: Ports::open(ep, &LAUNCHER_END)?,
            pending: VecDeque::new(),
        })
    }

    /// The next pause, waiting at most `timeout` for it (None if none came). A malformed
    /// message is skipped with a warning.
    pub fn next_pause(&mut self, timeout: Duration) -> Result<Option<Paused>, TransportError> {
        let start = Instant::now();
        loop {
            let (pending, service) = (&mut self.pending, self.ports.in_service.clone());
            self.ports.drain(|b| match Paused::decode(b) {
                Some(p) => pending.push_back(p),
                None => tracing::warn!(%service, "malformed pause message ({} bytes) skipped", b.len()),
            })?;
            let left = timeout.saturating_sub(start.elapsed());
            if !self.pending.is_empty() || left.is_zero() {
                return Ok(self.pending.pop_front());
            }
            self.ports.wait(left)?;
        }
    }

    /// Lets the coordinator go on from the pause at `step`.
    pub fn go(&mut self, step: u64) -> Result<(), TransportError> {
        self.ports.send(&step.to_le_bytes()).map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TransportConfig;

    fn cfg(tag: &str) -> TransportConfig {
        static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut c = TransportConfig::new(format!("t{}-{n}-{tag}", std::process::id()), 5);
        c.handle_signals = false;
        c
    }

    #[test]
    fn a_pause_message_round_trips_and_a_short_one_is_refused() {
        let p = Paused {
            step: 1234,
            dead: vec![2, 5],
        };
        assert_eq!(Paused::decode(&p.encode()), Some(p.clone()));
        assert!(p.encode().len() <= Paused::max_len(5));
        assert_eq!(Paused::decode(&p.encode()[..15]), None);
        assert_eq!(Paused::decode(&[0; 4]), None);
    }

    /// A launcher on a thread of its own: it opens its end, waits for the first pause and
    /// answers it (`answer`) or drops its end without answering; returns once its end is open.
    fn launcher(c: &TransportConfig, answer: bool) -> std::thread::JoinHandle<Paused> {
        let (tx, rx) = std::sync::mpsc::channel();
        let c = c.clone();
        let thread = std::thread::spawn(move || {
            let ep = Endpoint::open(&c, Role::Launcher).expect("launcher");
            let mut link = LauncherLink::open(&ep).expect("link");
            tx.send(()).expect("ready");
            let p = loop {
                if let Some(p) = link.next_pause(Duration::from_millis(50)).expect("next") {
                    break p;
                }
            };
            if answer {
                link.go(p.step).expect("go");
            }
            p
        });
        rx.recv().expect("launcher ready");
        thread
    }

    #[test]
    fn the_coordinator_goes_on_when_the_launcher_answers_its_step() {
        let c = cfg("go");
        let launcher = launcher(&c, true);
        let ep = Endpoint::open(&c, Role::Coordinator).expect("coordinator");
        let mut link = PauseLink::open(&ep).expect("link");
        let t = Instant::now();
        // The go is read even if the launcher's end is gone by then.
        link.pause(17, &[3], Duration::from_secs(10)).expect("pause");
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
        let seen = launcher.join().expect("launcher thread");
        assert_eq!(
            seen,
            Paused {
                step: 17,
                dead: vec![3]
            }
        );
    }

    #[test]
    fn a_pause_fails_naming_the_launcher_when_there_is_none_or_it_goes() {
        let c = cfg("gone");
        let ep = Endpoint::open(&c, Role::Coordinator).expect("coordinator");
        let mut link = PauseLink::open(&ep).expect("link");
        let e = link.pause(3, &[], Duration::from_secs(10)).unwrap_err();
        assert!(matches!(e, PauseError::NoLauncher { step: 3, .. }), "{e}");
        assert!(e.to_string().contains(&format!("{}/launcher", c.run_id)), "{e}");
        // A launcher that reads the pause, then drops its end without answering.
        let launcher = launcher(&c, false);
        let t = Instant::now();
        let e = link.pause(4, &[1], Duration::from_secs(10)).unwrap_err();
        launcher.join().expect("launcher thread");
        assert!(matches!(e, PauseError::LauncherGone { step: 4, .. }), "{e}");
        assert!(t.elapsed() < Duration::from_secs(5), "noticed after {:?}", t.elapsed());
    }

    #[test]
    fn a_launcher_that_never_answers_is_given_up_after_the_deadline() {
        let c = cfg("late");
        let l_ep = Endpoint::open(&c, Role::Launcher).expect("launcher");
        let _l = LauncherLink::open(&l_ep).expect("link");
        let ep = Endpoint::open(&c, Role::Coordinator).expect("coordinator");
        let mut link = PauseLink::open(&ep).expect("link");
        let t = Instant::now();
        let e = link.pause(9, &[], Duration::from_millis(300)).unwrap_err();
        assert!(matches!(e, PauseError::NoGo { step: 9, .. }), "{e}");
        let took = t.elapsed();
        assert!(
            took >= Duration::from_millis(300) && took < Duration::from_secs(3),
            "{took:?}"
        );
    }
}

//! The iceoryx2 implementation of the transport seam.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::{
    AllocationStrategy, BackpressureStrategy, NodeBuilder, NodeName, PortFactory as _, ServiceName, SignalHandlingMode,
};

use super::config::TransportConfig;
use super::error::TransportError;
use super::flavor::{Flavor, Futex};
use super::logging::init_logging;
use super::signals;
use super::{PortCounts, Role, Topic, WaitOutcome, WaitPolicy, Wake};

type Svc<F> = <F as Flavor>::Service;
type PubSubFactory<F> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc<F>, [u8], u64>;
type EventFactory<F> = iceoryx2::service::port_factory::event::PortFactory<Svc<F>>;
type IoxPublisher<F> = iceoryx2::port::publisher::Publisher<Svc<F>, [u8], u64>;
type IoxSubscriber<F> = iceoryx2::port::subscriber::Subscriber<Svc<F>, [u8], u64>;
type IoxNotifier<F> = iceoryx2::port::notifier::Notifier<Svc<F>>;
type IoxListener<F> = iceoryx2::port::listener::Listener<Svc<F>>;

/// The iceoryx2 configuration, built in code (no config file is read, so iceoryx2's
/// "no config file found" warning never appears). It is iceoryx2's built-in default (prefix
/// `iox2_`) but for the root of the records ([`shm_root`]) and the dead-node scans, which are
/// off; every service sets its limits explicitly.
pub(crate) fn iox_config() -> &'static Config {
    static CONFIG: OnceLock<Config> = OnceLock::new();
    CONFIG.get_or_init(|| {
        let mut c = Config::default();
        // Every node creation would otherwise scan and try to clean every dead node on the
        // machine; with 100 processes starting at once over a few hundred stale entries that
        // contention stalls start-up for seconds. We clean our own run's dead nodes explicitly
        // (`dead_nodes`, `cleanup_run`).
        c.global.node.cleanup_dead_nodes_on_creation = false;
        c.global.node.cleanup_dead_nodes_on_destruction = false;
        // Likewise every service open: it reads the record of every node attached to the
        // service (a TOML file each, and a lock probe) to look for dead ones — O(N) per open,
        // O(N²) for a swarm's start-up, 100 agents × the shared topics × 102 nodes. Services
        // are per run, and the plant removes what a dead agent left (`dead_nodes`) when it
        // detects the death, before any restart can open its ports again.
        c.global.service.cleanup_dead_nodes_on_open = false;
        if let Some(root) = shm_root() {
            c.global.set_root_path(&root);
        }
        c
    })
}

/// Where the node and service records live: `/dev/shm/iceoryx2/` when `/dev/shm` is there,
/// iceoryx2's `/tmp/iceoryx2/` otherwise. A run creates and removes a few files per port; on
/// this VM's ext4 `/tmp` each creation scans the inode bitmap past recently deleted inodes
/// (`recently_deleted`), which made start-up at N = 100 take 2.3–2.9 s. tmpfs has no such scan.
fn shm_root() -> Option<iceoryx2::prelude::Path> {
    use iceoryx2::prelude::SemanticString;
    const ROOT: &[u8] = b"/dev/shm/iceoryx2/";
    std::path::Path::new("/dev/shm")
        .is_dir()
        .then(|| iceoryx2::prelude::Path::new(ROOT).ok())
        .flatten()
}

fn signal_mode(cfg: &TransportConfig) -> SignalHandlingMode {
    if cfg.handle_signals {
        SignalHandlingMode::HandleTerminationRequests
    } else {
        SignalHandlingMode::Disabled
    }
}

/// One process's access to the transport: owns the iceoryx2 node `<run-id>/<role>`. Ports
/// created from it stay valid on their own (they keep the service alive), but keep the
/// endpoint alive as long as its ports: dropping it removes the node. `F` is the iceoryx2
/// service type ([`Futex`] unless a reference measurement asks for another).
pub struct Endpoint<F: Flavor = Futex> {
    cfg: TransportConfig,
    role: Role,
    node_name: String,
    node: Node<Svc<F>>,
}

impl<F: Flavor> std::fmt::Debug for Endpoint<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Endpoint")
            .field("node", &self.node_name)
            .field("agents", &self.cfg.agents)
            .finish()
    }
}

impl Endpoint {
    /// Creates the node `<run-id>/<role>`. Installs the iceoryx2 → `tracing` log forwarder on
    /// first use.
    pub fn open(cfg: &TransportConfig, role: Role) -> Result<Self, TransportError> {
        Self::open_as(cfg, role)
    }
}

impl<F: Flavor> Endpoint<F> {
    /// [`Endpoint::open`] on the service type `F`.
    pub fn open_as(cfg: &TransportConfig, role: Role) -> Result<Self, TransportError> {
        cfg.validate()?;
        init_logging();
        let node_name = format!("{}/{role}", cfg.run_id);
        if cfg.handle_signals {
            // Before the node exists: a signal during its creation must not kill us half-way.
            signals::install();
            if signals::requested() {
                return Err(TransportError::Interrupted { opening: node_name });
            }
        }
        let name = NodeName::new(&node_name).map_err(|e| TransportError::NodeCreate {
            node: node_name.clone(),
            detail: format!("invalid node name: {e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(iox_config())
            .signal_handling_mode(signal_mode(cfg))
            .create::<Svc<F>>()
            .map_err(|e| TransportError::NodeCreate {
                node: node_name.clone(),
                detail: format!("{e:?}"),
            })?;
        Ok(Self {
            cfg: cfg.clone(),
            role,
            node_name,
            node,
        })
    }

    pub fn config(&self) -> &TransportConfig {
        &self.cfg
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// The node name, `<run-id>/<role>`.
    pub fn node_name(&self) -> &str {
        &self.node_name
    }

    /// True once SIGINT/SIGTERM was received (with `handle_signals`); it stays true. Takes
    /// iceoryx2's signal-handler mutex: check it between steps, not in a hot loop.
    pub fn termination_requested(&self) -> bool {
        self.cfg.handle_signals && signals::requested()
    }

    /// Fails with [`TransportError::Interrupted`] once SIGINT/SIGTERM arrived, so that an
    /// interrupted start-up stops before the next service instead of after the last.
    fn check_interrupted(&self, service: &str) -> Result<(), TransportError> {
        if self.termination_requested() {
            return Err(TransportError::Interrupted {
                opening: service.to_string(),
            });
        }
        Ok(())
    }

    fn service_name(&self, name: &str) -> Result<ServiceName, TransportError> {
        ServiceName::new(name).map_err(|e| TransportError::ServiceOpen {
            service: name.to_string(),
            detail: format!("invalid service name: {e:?}"),
        })
    }

    fn open_pubsub(&self, topic: Topic) -> Result<(String, PubSubFactory<F>), TransportError> {
        let name = topic.service_name(&self.cfg.run_id);
        let l = self.cfg.pubsub_limits(topic);
        let factory = self.open_service(&name, |builder| {
            builder
                .publish_subscribe::<[u8]>()
                .user_header::<u64>()
                .max_publishers(l.max_publishers)
                .max_subscribers(l.max_subscribers)
                .max_nodes(l.max_nodes)
                .subscriber_max_buffer_size(l.buffer_size)
                .subscriber_max_borrowed_samples(l.max_borrowed)
                .history_size(l.history)
                // A full buffer is never overwritten: overflow is made impossible by sizing,
                // and if it happens anyway (a stuck reader) the sender learns it.
                .enable_safe_overflow(false)
                .open_or_create()
                .map_err(|e| format!("{e:?}"))
        })?;
        Ok((name, factory))
    }

    fn open_event(&self, wake: Wake) -> Result<(String, EventFactory<F>), TransportError> {
        let name = wake.service_name(&self.cfg.run_id);
        let l = self.cfg.event_limits(wake);
        let factory = self.open_service(&name, |builder| {
            builder
                .event()
                // Only EventId 0 is ever sent. The default (255) makes every `try_wait` swap 256
                // shared atomics (32 cache lines), which showed up as the agents' top symbol.
                .event_id_max_value(0)
                .max_listeners(l.max_listeners)
                .max_notifiers(l.max_notifiers)
                .max_nodes(l.max_nodes)
                .open_or_create()
                .map_err(|e| format!("{e:?}"))
        })?;
        Ok((name, factory))
    }

    /// Opens (or creates) the service `name` with `open`, retrying for up to 5 s while another
    /// process is still creating it (`HangsInCreation`, `IsBeingCreatedByAnotherInstance`:
    /// under load, 100 processes open the same services at once and `open_or_create` gives up
    /// early). A SIGINT/SIGTERM before or during an attempt ends it with `Interrupted`.
    pub(crate) fn open_service<T>(
        &self,
        name: &str,
        mut open: impl FnMut(iceoryx2::service::builder::Builder<Svc<F>>) -> Result<T, String>,
    ) -> Result<T, TransportError> {
        let service = self.service_name(name)?;
        let start = Instant::now();
        loop {
            self.check_interrupted(name)?;
            match open(self.node.service_builder(&service)) {
                Ok(f) => return Ok(f),
                Err(e)
                    if (e.contains("InCreation")
                        || e.contains("BeingCreated")
                        || e.contains("IsMarkedForDestruction"))
                        && start.elapsed() < Duration::from_secs(5) =>
                {
                    std::thread::sleep(Duration::from_millis(2));
                }
                Err(detail) => {
                    // A signal during the attempt fails it with iceoryx2's `Interrupt`: say why.
                    self.check_interrupted(name)?;
                    return Err(TransportError::ServiceOpen {
                        service: name.to_string(),
                        detail,
                    });
                }
            }
        }
    }

    /// A publisher on `topic`. Messages are at most `max_len()` bytes.
    pub fn publisher(&self, topic: Topic) -> Result<Publisher<F>, TransportError> {
        let (service, factory) = self.open_pubsub(topic)?;
        let l = self.cfg.pubsub_limits(topic);
        let timeout = self.cfg.send_timeout;
        let warn_service = service.clone();
        let port = factory
            .publisher_builder()
            .initial_max_slice_len(l.max_slice_len)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(l.max_loaned)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &BackpressureInfo| {
                if info.retries == 0 {
                    tracing::warn!(
                        service = %warn_service,
                        receiver = info.receiver_port_id,
                        "subscriber buffer full; retrying for at most {timeout:?}"
                    );
                }
                if info.elapsed_time < timeout {
                    BackpressureAction::Retry
                } else {
                    // deliver to everybody else, then return an error from send()
                    BackpressureAction::DiscardDataAndFail
                }
            })
            .create()
            .map_err(|e| TransportError::PortCreate {
                service: service.clone(),
                port: "publisher",
                detail: format!("{e:?}"),
            })?;
        Ok(Publisher {
            service,
            max_len: l.max_slice_len,
            scratch: vec![0; l.max_slice_len],
            port,
            factory,
        })
    }

    /// A subscriber on `topic`; it receives what is published after it was created (plus
    /// `control_history` samples on [`Topic::Control`]).
    pub fn subscriber(&self, topic: Topic) -> Result<Subscriber<F>, TransportError> {
        let (service, factory) = self.open_pubsub(topic)?;
        let l = self.cfg.pubsub_limits(topic);
        let port = factory
            .subscriber_builder()
            .buffer_size(l.buffer_size)
            .create()
            .map_err(|e| TransportError::PortCreate {
                service: service.clone(),
                port: "subscriber",
                detail: format!("{e:?}"),
            })?;
        Ok(Subscriber { service, port, factory })
    }

    /// A notifier on the event service `wake`.
    pub fn notifier(&self, wake: Wake) -> Result<Notifier<F>, TransportError> {
        let (service, factory) = self.open_event(wake)?;
        let port = factory
            .notifier_builder()
            .create()
            .map_err(|e| TransportError::PortCreate {
                service: service.clone(),
                port: "notifier",
                detail: format!("{e:?}"),
            })?;
        Ok(Notifier { service, port, factory })
    }

    /// A waiter (a listener) on the event service `wake`, blocking by default.
    pub fn waiter(&self, wake: Wake) -> Result<Waiter<F>, TransportError> {
        let (service, factory) = self.open_event(wake)?;
        let listener = factory
            .listener_builder()
            .create()
            .map_err(|e| TransportError::PortCreate {
                service: service.clone(),
                port: "listener",
                detail: format!("{e:?}"),
            })?;
        Ok(Waiter {
            service,
            factory,
            policy: WaitPolicy::Block,
            handle_signals: self.cfg.handle_signals,
            listener,
        })
    }
}

/// Sends byte messages on one topic.
pub struct Publisher<F: Flavor = Futex> {
    service: String,
    max_len: usize,
    /// Where messages are encoded before the exact number of bytes is loaned: encoding
    /// straight into a sample loaned at the longest length would zero-fill (and so pull into
    /// the cache and dirty) kilobytes of shared memory per send that nobody reads.
    scratch: Vec<u8>,
    port: IoxPublisher<F>,
    factory: PubSubFactory<F>,
}

impl<F: Flavor> Publisher<F> {
    /// The service name, `<run-id>/<topic>`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Longest message this publisher can send.
    pub fn max_len(&self) -> usize {
        self.max_len
    }

    /// Current number of publishers and subscribers on the service.
    pub fn counts(&self) -> PortCounts {
        let d = self.factory.dynamic_config();
        PortCounts {
            senders: d.number_of_publishers(),
            receivers: d.number_of_subscribers(),
        }
    }

    /// Lets `write` encode into a `capacity`-byte buffer (it returns how many bytes it wrote),
    /// then loans exactly those bytes in shared memory and sends them. Allocates nothing per
    /// message. Returns the number of subscribers reached.
    pub fn send_with<E>(
        &mut self,
        capacity: usize,
        write: impl FnOnce(&mut [u8]) -> Result<usize, E>,
    ) -> Result<usize, TransportError>
    where
        E: Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
    {
        if capacity > self.max_len {
            return Err(TransportError::MessageTooLong {
                service: self.service.clone(),
                len: capacity,
                max: self.max_len,
            });
        }
        let written = write(&mut self.scratch[..capacity]).map_err(|e| TransportError::Encode {
            service: self.service.clone(),
            source: e.into(),
        })?;
        if written > capacity {
            return Err(TransportError::EncodedTooLong {
                service: self.service.clone(),
                written,
                capacity,
            });
        }
        loan_and_send::<F>(&self.port, &self.service, &self.scratch[..written])
    }

    /// Sends a copy of `bytes`. Returns the number of subscribers reached.
    pub fn send(&mut self, bytes: &[u8]) -> Result<usize, TransportError> {
        if bytes.len() > self.max_len {
            return Err(TransportError::MessageTooLong {
                service: self.service.clone(),
                len: bytes.len(),
                max: self.max_len,
            });
        }
        loan_and_send::<F>(&self.port, &self.service, bytes)
    }
}

/// Loans `bytes.len()` bytes on `port`, copies `bytes` in and sends them (the length travels
/// in the user header).
fn loan_and_send<F: Flavor>(port: &IoxPublisher<F>, service: &str, bytes: &[u8]) -> Result<usize, TransportError> {
    let sample = port.loan_slice_uninit(bytes.len()).map_err(|e| TransportError::Loan {
        service: service.to_string(),
        len: bytes.len(),
        detail: format!("{e:?}"),
    })?;
    let mut sample = sample.write_from_slice(bytes);
    *sample.user_header_mut() = bytes.len() as u64;
    sample.send().map_err(|e| TransportError::Send {
        service: service.to_string(),
        detail: format!("{e:?}"),
    })
}

/// Receives byte messages on one topic.
pub struct Subscriber<F: Flavor = Futex> {
    service: String,
    port: IoxSubscriber<F>,
    factory: PubSubFactory<F>,
}

impl<F: Flavor> Subscriber<F> {
    /// The service name, `<run-id>/<topic>`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Current number of publishers and subscribers on the service.
    pub fn counts(&self) -> PortCounts {
        let d = self.factory.dynamic_config();
        PortCounts {
            senders: d.number_of_publishers(),
            receivers: d.number_of_subscribers(),
        }
    }

    /// Calls `f` with every message available now (per publisher in send order), returns how
    /// many there were. The slice is valid only during the call.
    pub fn drain(&mut self, mut f: impl FnMut(&[u8])) -> Result<usize, TransportError> {
        self.drain_until(|bytes| {
            f(bytes);
            false
        })
    }

    /// As [`Self::drain`], but stops after the message for which `f` returns true (the rest
    /// stays for the next call): a reader that has what it came for saves the receive that
    /// would only find the queue empty. Returns how many messages `f` saw.
    pub fn drain_until(&mut self, mut f: impl FnMut(&[u8]) -> bool) -> Result<usize, TransportError> {
        let mut count = 0;
        loop {
            match self.port.receive() {
                Ok(Some(sample)) => {
                    let payload = sample.payload();
                    let len = usize::try_from(*sample.user_header())
                        .unwrap_or(usize::MAX)
                        .min(payload.len());
                    count += 1;
                    if f(&payload[..len]) {
                        return Ok(count);
                    }
                }
                Ok(None) => return Ok(count),
                Err(e) => {
                    return Err(TransportError::Receive {
                        service: self.service.clone(),
                        detail: format!("{e:?}"),
                    })
                }
            }
        }
    }
}

/// Wakes every [`Waiter`] of one event service.
pub struct Notifier<F: Flavor = Futex> {
    service: String,
    port: IoxNotifier<F>,
    factory: EventFactory<F>,
}

impl<F: Flavor> Notifier<F> {
    /// The service name, `<run-id>/wake/<target>`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Current number of notifiers and listeners on the service.
    pub fn counts(&self) -> PortCounts {
        let d = self.factory.dynamic_config();
        PortCounts {
            senders: d.number_of_notifiers(),
            receivers: d.number_of_listeners(),
        }
    }

    /// Wakes all listeners; returns how many were notified.
    pub fn notify(&self) -> Result<usize, TransportError> {
        self.port.notify().map_err(|e| TransportError::Notify {
            service: self.service.clone(),
            detail: format!("{e:?}"),
        })
    }
}

/// How long one kernel wait lasts at most before the waiter looks at its termination flag
/// again: a SIGINT/SIGTERM normally ends the wait at once (EINTR), this only bounds the case
/// where the signal landed just before the wait began.
const SIGNAL_CHECK_PERIOD: Duration = Duration::from_millis(50);

/// Waits for notifications of one event service, with an accurate deadline (with [`Futex`], a
/// futex wait: see [`super::futex`]; with [`super::Socket`], iceoryx2's own listener wait).
pub struct Waiter<F: Flavor = Futex> {
    service: String,
    factory: EventFactory<F>,
    policy: WaitPolicy,
    /// Whether SIGINT/SIGTERM end a wait (`TransportConfig::handle_signals`).
    handle_signals: bool,
    listener: IoxListener<F>,
}

impl<F: Flavor> Waiter<F> {
    /// The service name, `<run-id>/wake/<target>`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Current number of notifiers and listeners on the service.
    pub fn counts(&self) -> PortCounts {
        let d = self.factory.dynamic_config();
        PortCounts {
            senders: d.number_of_notifiers(),
            receivers: d.number_of_listeners(),
        }
    }

    pub fn policy(&self) -> WaitPolicy {
        self.policy
    }

    pub fn set_policy(&mut self, policy: WaitPolicy) {
        self.policy = policy;
    }

    fn wait_error(&self, what: &str, e: impl std::fmt::Debug) -> TransportError {
        TransportError::Wait {
            service: self.service.clone(),
            detail: format!("{what}: {e:?}"),
        }
    }

    /// Consumes every pending notification without blocking; returns how many there were.
    /// No system call: a few atomics in shared memory.
    pub fn drain(&mut self) -> Result<u64, TransportError> {
        self.listener
            .try_wait(|_| {})
            .map_err(|e| self.wait_error("try_wait", e))
    }

    /// Waits until a notification arrives (consuming all pending ones) or `timeout` passes.
    /// Notifications sent before the call are not lost: they make it return at once.
    pub fn wait(&mut self, timeout: Duration) -> Result<WaitOutcome, TransportError> {
        let start = Instant::now();
        if self.drain()? > 0 {
            return Ok(WaitOutcome::Notified);
        }
        if let WaitPolicy::SpinThenBlock(spin) = self.policy {
            let spin = spin.min(timeout);
            while start.elapsed() < spin {
                std::thread::yield_now();
                if self.drain()? > 0 {
                    return Ok(WaitOutcome::Notified);
                }
            }
        }
        loop {
            // Before every sleep (not every poll: it takes a mutex): a SIGINT/SIGTERM that
            // came while this process computed would otherwise be seen only after a slice.
            if self.handle_signals && signals::requested() {
                return Ok(WaitOutcome::Interrupted);
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                return Ok(WaitOutcome::TimedOut);
            }
            let slice = (timeout - elapsed).min(SIGNAL_CHECK_PERIOD);
            match self.listener.timed_wait(|_| {}, slice) {
                Ok(0) => {}
                Ok(_) => return Ok(WaitOutcome::Notified),
                // EINTR: SIGINT/SIGTERM end the wait; any other signal just restarts it.
                Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(self.wait_error("timed_wait", e)),
            }
        }
    }
}

//! The iceoryx2 implementation of the transport seam: the process's node ([`Endpoint`]), the
//! services it opens and the ports it creates on them. The ports themselves are in [`ports`]
//! (publish-subscribe, notifier) and [`waiter`] (the listener and its deadline).

mod ports;
mod waiter;

pub(crate) use ports::{loan_and_send, payload};
pub use ports::{Notifier, Publisher, Subscriber};
pub use waiter::Waiter;

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::{
    AllocationStrategy, BackpressureStrategy, NodeBuilder, NodeName, PortFactory as _, ServiceName, SignalHandlingMode,
};

use crate::config::{TransportConfig, MAX_BORROWED};
use crate::error::TransportError;
use crate::flavor::{Flavor, Futex};
use crate::logging::init_logging;
use crate::signals;
use crate::{PortCounts, Role, Topic, WaitPolicy, Wake};

pub(crate) type Svc<F> = <F as Flavor>::Service;
pub(crate) type PubSubFactory<F> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc<F>, [u8], u64>;
pub(crate) type EventFactory<F> = iceoryx2::service::port_factory::event::PortFactory<Svc<F>>;
pub(crate) type IoxPublisher<F> = iceoryx2::port::publisher::Publisher<Svc<F>, [u8], u64>;
pub(crate) type IoxSubscriber<F> = iceoryx2::port::subscriber::Subscriber<Svc<F>, [u8], u64>;
pub(crate) type IoxNotifier<F> = iceoryx2::port::notifier::Notifier<Svc<F>>;
pub(crate) type IoxListener<F> = iceoryx2::port::listener::Listener<Svc<F>>;

/// The iceoryx2 configuration, built in code (no config file is read, so iceoryx2's
/// "no config file found" warning never appears). It is iceoryx2's built-in default (prefix
/// `iox2_`) but for the root of the records ([`root_path`]) and the dead-node scans, which are
/// off; every service sets its limits explicitly. A namespace ([`NAMESPACE_VAR`]) has a root
/// and a file prefix of its own.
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
        let ns = namespace();
        if let Some(root) = root_path(ns.as_deref()) {
            c.global.set_root_path(&root);
        }
        if let Some(prefix) = ns.as_deref().and_then(|t| file_name(&format!("iox2_{t}_"))) {
            c.global.prefix = prefix;
        }
        c
    })
}

/// The configuration of an agent's nodes: [`iox_config`] with room for `spare_ports + 1`
/// expired connections per subscriber instead of iceoryx2's 128.
///
/// A subscriber preallocates one connection per possible publisher plus this many for
/// publishers that are gone while it still holds their samples. Every service an agent reads
/// (control, states, its neighbours' broadcasts) has at most `spare_ports + 1` publishers, so
/// that many always suffice; with 128, each of a grouped process's thousand subscribers faulted
/// in and copied a slot map of ≈ 133 connections, the largest cost of its start-up
/// (docs/BENCHMARKS.md). The plant and the coordinator keep the default: they read the
/// controls, which every agent process publishes.
fn agent_iox_config(spare_ports: usize) -> &'static Config {
    static CONFIG: OnceLock<Config> = OnceLock::new();
    CONFIG.get_or_init(|| {
        let mut c = iox_config().clone();
        c.defaults.publish_subscribe.subscriber_expired_connection_buffer = (spare_ports + 1).max(MAX_BORROWED);
        c
    })
}

/// The environment variable naming a separate iceoryx2 namespace: processes with different
/// values (or one unset) never see each other's nodes, services or shared memory, and a
/// clean-up of leftovers in one never touches another's. For tests that crash runs on purpose.
pub const NAMESPACE_VAR: &str = "DSTC_IOX2_NAMESPACE";

/// The namespace tag of [`NAMESPACE_VAR`]: `[A-Za-z0-9]`, 1–24 bytes; anything else is
/// ignored with a warning (the default namespace is used).
fn namespace() -> Option<String> {
    let tag = std::env::var(NAMESPACE_VAR).ok()?;
    let ok = !tag.is_empty() && tag.len() <= 24 && tag.bytes().all(|b| b.is_ascii_alphanumeric());
    if !ok {
        tracing::warn!("{NAMESPACE_VAR}={tag:?}: not 1–24 letters or digits; ignored");
    }
    ok.then_some(tag)
}

fn file_name(s: &str) -> Option<iceoryx2::prelude::FileName> {
    use iceoryx2::prelude::SemanticString;
    iceoryx2::prelude::FileName::new(s.as_bytes()).ok()
}

/// Where the node and service records live: `/dev/shm/iceoryx2/` when `/dev/shm` is there,
/// iceoryx2's `/tmp/iceoryx2/` otherwise. A run creates and removes a few files per port; on
/// this VM's ext4 `/tmp` each creation scans the inode bitmap past recently deleted inodes
/// (`recently_deleted`), which made start-up at N = 100 take 2.3–2.9 s. tmpfs has no such scan.
/// In a namespace ([`NAMESPACE_VAR`]) the root is `iceoryx2-<tag>/` beside the default one.
fn root_path(namespace: Option<&str>) -> Option<iceoryx2::prelude::Path> {
    use iceoryx2::prelude::SemanticString;
    let dir = match namespace {
        Some(t) => format!("iceoryx2-{t}/"),
        None => "iceoryx2/".to_string(),
    };
    let root = if std::path::Path::new("/dev/shm").is_dir() {
        format!("/dev/shm/{dir}")
    } else if namespace.is_some() {
        format!("/tmp/{dir}")
    } else {
        return None;
    };
    iceoryx2::prelude::Path::new(root.as_bytes()).ok()
}

/// How a failed port creation on `service` reads: which port, and iceoryx2's error.
pub(crate) fn port_error<'a, E: std::error::Error + Send + Sync + 'static>(
    service: &'a str,
    port: &'static str,
) -> impl FnOnce(E) -> TransportError + 'a {
    move |e| TransportError::PortCreate {
        service: service.to_string(),
        port,
        source: e.into(),
    }
}

/// The publishers and subscribers now on a publish-subscribe service.
pub(crate) fn pubsub_counts<F: Flavor>(factory: &PubSubFactory<F>) -> PortCounts {
    let d = factory.dynamic_config();
    PortCounts {
        senders: d.number_of_publishers(),
        receivers: d.number_of_subscribers(),
    }
}

/// The notifiers and listeners now on an event service.
fn event_counts<F: Flavor>(factory: &EventFactory<F>) -> PortCounts {
    let d = factory.dynamic_config();
    PortCounts {
        senders: d.number_of_notifiers(),
        receivers: d.number_of_listeners(),
    }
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
            source: e.into(),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(match role {
                Role::Agent(_) => agent_iox_config(cfg.spare_ports),
                _ => iox_config(),
            })
            .signal_handling_mode(signal_mode(cfg))
            .create::<Svc<F>>()
            .map_err(|e| TransportError::NodeCreate {
                node: node_name.clone(),
                source: e.into(),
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
            source: e.into(),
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
                Err(why) => {
                    // A signal during the attempt fails it with iceoryx2's `Interrupt`: say why.
                    self.check_interrupted(name)?;
                    return Err(TransportError::ServiceOpen {
                        service: name.to_string(),
                        source: why.into(),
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
            .set_backpressure_handler(skip_stuck_readers(warn_service, timeout))
            .create()
            .map_err(port_error(&service, "publisher"))?;
        Ok(Publisher::new(service, l.max_slice_len, port, factory))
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
            .map_err(port_error(&service, "subscriber"))?;
        Ok(Subscriber::new(service, port, factory))
    }

    /// A notifier on the event service `wake`.
    pub fn notifier(&self, wake: Wake) -> Result<Notifier<F>, TransportError> {
        let (service, factory) = self.open_event(wake)?;
        let port = factory
            .notifier_builder()
            .create()
            .map_err(port_error(&service, "notifier"))?;
        Ok(Notifier::new(service, port, factory))
    }

    /// A waiter (a listener) on the event service `wake`, blocking by default.
    pub fn waiter(&self, wake: Wake) -> Result<Waiter<F>, TransportError> {
        let (service, factory) = self.open_event(wake)?;
        let listener = factory
            .listener_builder()
            .create()
            .map_err(port_error(&service, "listener"))?;
        Ok(Waiter::new(
            service,
            factory,
            WaitPolicy::Block,
            self.cfg.handle_signals,
            listener,
        ))
    }
}

/// The backpressure handler of a run's publishers. In lockstep no member of the run falls more
/// than a step behind, and the buffers hold `slack_steps`, so a full buffer is a reader outside
/// the lockstep: a dead node not yet cleaned up, or a program that opened a subscriber on the
/// run's service and stopped reading (iceoryx2 0.10 cannot refuse it). Such a reader is waited
/// for once, up to `timeout`, then skipped — its samples discarded, everybody else served —
/// for the rest of this publisher's life, so it can neither block nor fail the run. It is named
/// in the log once.
fn skip_stuck_readers(service: String, timeout: Duration) -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send {
    let stuck = std::sync::Mutex::new(Vec::<u128>::new());
    move |info: &BackpressureInfo| {
        let Ok(mut stuck) = stuck.lock() else {
            return BackpressureAction::DiscardData;
        };
        if stuck.contains(&info.receiver_port_id) {
            return BackpressureAction::DiscardData;
        }
        if info.retries == 0 {
            tracing::debug!(%service, receiver = info.receiver_port_id, "subscriber buffer full; waiting for at most {timeout:?}");
        }
        if info.elapsed_time < timeout {
            return BackpressureAction::Retry;
        }
        tracing::warn!(
            %service,
            receiver = info.receiver_port_id,
            "a subscriber has not read for {timeout:?} with its buffer full (a dead node, or a \
             program outside the run): its samples are discarded from now on"
        );
        stuck.push(info.receiver_port_id);
        BackpressureAction::DiscardData
    }
}

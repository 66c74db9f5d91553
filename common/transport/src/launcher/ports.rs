//! The ports of one end of the pause link: the services' names, how each end uses them, and
//! the publisher, subscriber, notifier and listener it opens on them.

use std::time::Duration;

use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::{AllocationStrategy, BackpressureStrategy};

use super::Paused;
use crate::error::TransportError;
use crate::flavor::Flavor;
use crate::ipc::{
    loan_and_send, payload, port_error, pubsub_counts, EventFactory, IoxListener, IoxNotifier, IoxPublisher,
    IoxSubscriber, PubSubFactory,
};
use crate::{signals, Endpoint, PortCounts};

/// The services of the pauses of one run, `<run-id>/launcher/<what>`.
fn service(run_id: &str, what: &str) -> String {
    format!("{run_id}/launcher/{what}")
}

/// One publisher, subscriber, notifier and listener: one end of the pause link.
pub(super) struct Ports<F: Flavor> {
    /// Name of the service `send` publishes on.
    pub(super) out_service: String,
    send: IoxPublisher<F>,
    /// Name of the service `recv` reads.
    pub(super) in_service: String,
    recv: IoxSubscriber<F>,
    recv_factory: PubSubFactory<F>,
    notify: IoxNotifier<F>,
    listen: IoxListener<F>,
    handle_signals: bool,
}

/// Which way an end sends: its outgoing topic, incoming topic, the event it notifies and the
/// one it listens to.
pub(super) struct Ends {
    send: &'static str,
    recv: &'static str,
    notify: &'static str,
    listen: &'static str,
}

pub(super) const COORDINATOR_END: Ends = Ends {
    send: "paused",
    recv: "go",
    notify: "wake/launcher",
    listen: "wake/coordinator",
};
pub(super) const LAUNCHER_END: Ends = Ends {
    send: "go",
    recv: "paused",
    notify: "wake/coordinator",
    listen: "wake/launcher",
};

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
        .map_err(port_error(service, "publisher"))
}

impl<F: Flavor> Ports<F> {
    pub(super) fn open(ep: &Endpoint<F>, ends: &Ends) -> Result<Self, TransportError> {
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
            .map_err(port_error(&in_service, "subscriber"))?;
        let notify = open_event(ep, &notify_service)?
            .notifier_builder()
            .create()
            .map_err(port_error(&notify_service, "notifier"))?;
        let listen = open_event(ep, &listen_service)?
            .listener_builder()
            .create()
            .map_err(port_error(&listen_service, "listener"))?;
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
    pub(super) fn send(&mut self, bytes: &[u8]) -> Result<usize, TransportError> {
        let reached = loan_and_send::<F>(&self.send, &self.out_service, bytes)?;
        self.notify.notify().map_err(|e| TransportError::Notify {
            service: self.out_service.clone(),
            source: e.into(),
        })?;
        Ok(reached)
    }

    /// Calls `f` with every message available now.
    pub(super) fn drain(&mut self, mut f: impl FnMut(&[u8])) -> Result<(), TransportError> {
        loop {
            let sample = self.recv.receive().map_err(|e| TransportError::Receive {
                service: self.in_service.clone(),
                source: e.into(),
            })?;
            let Some(sample) = sample else { return Ok(()) };
            f(payload(sample.payload(), *sample.user_header()));
        }
    }

    /// Waits up to `timeout` for the other end's wake-up; false on a timeout or a signal that
    /// is not a termination request.
    pub(super) fn wait(&mut self, timeout: Duration) -> Result<bool, TransportError> {
        let woken = match self.listen.timed_wait(|_| {}, timeout) {
            Ok(n) => n > 0,
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => false,
            Err(e) => {
                return Err(TransportError::Wait {
                    service: self.in_service.clone(),
                    source: e.into(),
                })
            }
        };
        Ok(woken)
    }

    /// The ports on the incoming topic: no sender once the other end dropped its own.
    pub(super) fn incoming(&self) -> PortCounts {
        pubsub_counts::<F>(&self.recv_factory)
    }

    pub(super) fn interrupted(&self) -> bool {
        self.handle_signals && signals::requested()
    }
}

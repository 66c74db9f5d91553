//! The ports that move bytes and send wake-ups: [`Publisher`], [`Subscriber`], [`Notifier`].

use std::cell::Cell;

use super::{event_counts, pubsub_counts, EventFactory, IoxNotifier, IoxPublisher, IoxSubscriber, PubSubFactory};
use crate::error::TransportError;
use crate::flavor::{Flavor, Futex};
use crate::PortCounts;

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
    pub(super) fn new(service: String, max_len: usize, port: IoxPublisher<F>, factory: PubSubFactory<F>) -> Self {
        Self {
            service,
            max_len,
            scratch: vec![0; max_len],
            port,
            factory,
        }
    }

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
        pubsub_counts::<F>(&self.factory)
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
pub(crate) fn loan_and_send<F: Flavor>(
    port: &IoxPublisher<F>,
    service: &str,
    bytes: &[u8],
) -> Result<usize, TransportError> {
    let sample = port.loan_slice_uninit(bytes.len()).map_err(|e| TransportError::Loan {
        service: service.to_string(),
        len: bytes.len(),
        source: e.into(),
    })?;
    let mut sample = sample.write_from_slice(bytes);
    *sample.user_header_mut() = bytes.len() as u64;
    sample.send().map_err(|e| TransportError::Send {
        service: service.to_string(),
        source: e.into(),
    })
}

/// The message in a sample's `payload`: its first `len` bytes (the user header), at most all.
pub(crate) fn payload(payload: &[u8], len: u64) -> &[u8] {
    let len = usize::try_from(len).unwrap_or(usize::MAX).min(payload.len());
    &payload[..len]
}

/// Receives byte messages on one topic.
pub struct Subscriber<F: Flavor = Futex> {
    service: String,
    port: IoxSubscriber<F>,
    factory: PubSubFactory<F>,
}

impl<F: Flavor> Subscriber<F> {
    pub(super) fn new(service: String, port: IoxSubscriber<F>, factory: PubSubFactory<F>) -> Self {
        Self { service, port, factory }
    }

    /// The service name, `<run-id>/<topic>`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Current number of publishers and subscribers on the service.
    pub fn counts(&self) -> PortCounts {
        pubsub_counts::<F>(&self.factory)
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
                    count += 1;
                    if f(payload(sample.payload(), *sample.user_header())) {
                        return Ok(count);
                    }
                }
                Ok(None) => return Ok(count),
                Err(e) => {
                    return Err(TransportError::Receive {
                        service: self.service.clone(),
                        source: e.into(),
                    })
                }
            }
        }
    }
}

/// Wakes every [`Waiter`](super::Waiter) of one event service.
pub struct Notifier<F: Flavor = Futex> {
    service: String,
    port: IoxNotifier<F>,
    factory: EventFactory<F>,
    /// Notifications sent so far.
    sent: Cell<u64>,
}

impl<F: Flavor> Notifier<F> {
    pub(super) fn new(service: String, port: IoxNotifier<F>, factory: EventFactory<F>) -> Self {
        Self {
            service,
            port,
            factory,
            sent: Cell::new(0),
        }
    }

    /// Notifications this notifier has sent (each [`Self::notify`] that succeeded, whatever
    /// the number of listeners it reached).
    pub fn sent(&self) -> u64 {
        self.sent.get()
    }

    /// The service name, `<run-id>/wake/<target>`.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Current number of notifiers and listeners on the service.
    pub fn counts(&self) -> PortCounts {
        event_counts::<F>(&self.factory)
    }

    /// Wakes all listeners; returns how many were notified.
    pub fn notify(&self) -> Result<usize, TransportError> {
        let reached = self.port.notify().map_err(|e| TransportError::Notify {
            service: self.service.clone(),
            source: e.into(),
        })?;
        self.sent.set(self.sent.get() + 1);
        Ok(reached)
    }
}

//! The one error type of the transport seam. It carries no iceoryx2 types: the underlying
//! iceoryx2 error is kept as its `Debug` text in `detail`, so a later transport (Zenoh) can fill
//! the same variants.

use std::error::Error as StdError;

/// Everything that can fail in this crate. Each message names the service (or node,
/// or run) and the operation that failed.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The run id cannot be used as a name prefix.
    #[error("invalid run id {run_id:?}: {reason}")]
    InvalidRunId { run_id: String, reason: &'static str },

    /// The configuration is unusable (e.g. `agents == 0`, a zero message length).
    #[error("invalid transport config for run {run_id:?}: {reason}")]
    InvalidConfig { run_id: String, reason: String },

    /// Creating the per-process node failed.
    #[error("creating node {node:?} failed: {detail}")]
    NodeCreate { node: String, detail: String },

    /// Opening (or creating) a service failed — typically because another process opened it
    /// with different limits, i.e. with a different `TransportConfig`.
    #[error("opening service {service:?} failed: {detail}")]
    ServiceOpen { service: String, detail: String },

    /// SIGINT/SIGTERM arrived (with `TransportConfig::handle_signals`) before the node or
    /// service `opening` was opened: the process is asked to stop.
    #[error("interrupted (SIGINT/SIGTERM) before opening {opening:?}")]
    Interrupted { opening: String },

    /// Creating a port (publisher, subscriber, notifier, listener) failed.
    #[error("creating {port} on service {service:?} failed: {detail}")]
    PortCreate {
        service: String,
        port: &'static str,
        detail: String,
    },

    /// A message is longer than the service's maximum (`len` bytes asked, `max` allowed).
    #[error("message of {len} bytes exceeds the maximum of {max} bytes on service {service:?}")]
    MessageTooLong { service: String, len: usize, max: usize },

    /// Loaning a sample from the publisher's shared memory failed.
    #[error("loaning a {len}-byte sample on service {service:?} failed: {detail}")]
    Loan {
        service: String,
        len: usize,
        detail: String,
    },

    /// The caller's encoder failed while writing into the loaned sample.
    #[error("encoding a message for service {service:?} failed: {source}")]
    Encode {
        service: String,
        #[source]
        source: Box<dyn StdError + Send + Sync + 'static>,
    },

    /// The caller's encoder reported more bytes written than the buffer it was given.
    #[error("encoder reported {written} bytes written into a {capacity}-byte sample on service {service:?}")]
    EncodedTooLong {
        service: String,
        written: usize,
        capacity: usize,
    },

    /// Delivering a sample failed. With the sizing of this module this means a subscriber lagged
    /// by more than the configured slack for longer than `send_timeout` (it is stuck or dead);
    /// the other subscribers did receive the sample.
    #[error("sending on service {service:?} failed: {detail}")]
    Send { service: String, detail: String },

    /// Receiving a sample failed.
    #[error("receiving on service {service:?} failed: {detail}")]
    Receive { service: String, detail: String },

    /// Sending a notification failed.
    #[error("notifying on event service {service:?} failed: {detail}")]
    Notify { service: String, detail: String },

    /// Waiting for a notification failed.
    #[error("waiting on event service {service:?} failed: {detail}")]
    Wait { service: String, detail: String },

    /// Listing the nodes of the machine failed.
    #[error("listing the nodes of run {run_id:?} failed: {detail}")]
    NodeList { run_id: String, detail: String },
}

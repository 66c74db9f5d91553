//! The one error type of the transport seam. It names no iceoryx2 type: the underlying error is
//! kept as its `source` behind a [`Cause`], so a later transport (Zenoh) can fill the same
//! variants with its own errors.

use std::error::Error as StdError;

/// The underlying error of a [`TransportError`] (an iceoryx2 error, or a description where the
/// library gave none).
pub type Cause = Box<dyn StdError + Send + Sync + 'static>;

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
    #[error("creating node {node:?} failed")]
    NodeCreate {
        node: String,
        #[source]
        source: Cause,
    },

    /// Opening (or creating) a service failed — typically because another process opened it
    /// with different limits, i.e. with a different `TransportConfig`.
    #[error("opening service {service:?} failed")]
    ServiceOpen {
        service: String,
        #[source]
        source: Cause,
    },

    /// SIGINT/SIGTERM arrived (with `TransportConfig::handle_signals`) before the node or
    /// service `opening` was opened: the process is asked to stop.
    #[error("interrupted (SIGINT/SIGTERM) before opening {opening:?}")]
    Interrupted { opening: String },

    /// Creating a port (publisher, subscriber, notifier, listener) failed.
    #[error("creating {port} on service {service:?} failed")]
    PortCreate {
        service: String,
        port: &'static str,
        #[source]
        source: Cause,
    },

    /// A message is longer than the service's maximum (`len` bytes asked, `max` allowed).
    #[error("message of {len} bytes exceeds the maximum of {max} bytes on service {service:?}")]
    MessageTooLong { service: String, len: usize, max: usize },

    /// Loaning a sample from the publisher's shared memory failed.
    #[error("loaning a {len}-byte sample on service {service:?} failed")]
    Loan {
        service: String,
        len: usize,
        #[source]
        source: Cause,
    },

    /// The caller's encoder failed while writing into the loaned sample.
    #[error("encoding a message for service {service:?} failed")]
    Encode {
        service: String,
        #[source]
        source: Cause,
    },

    /// The caller's encoder reported more bytes written than the buffer it was given.
    #[error("encoder reported {written} bytes written into a {capacity}-byte sample on service {service:?}")]
    EncodedTooLong {
        service: String,
        written: usize,
        capacity: usize,
    },

    /// Delivering a sample failed (a subscriber that lags is skipped, not reported here; see
    /// `docs/transport.md`); the other subscribers did receive the sample.
    #[error("sending on service {service:?} failed")]
    Send {
        service: String,
        #[source]
        source: Cause,
    },

    /// Receiving a sample failed.
    #[error("receiving on service {service:?} failed")]
    Receive {
        service: String,
        #[source]
        source: Cause,
    },

    /// Sending a notification failed.
    #[error("notifying on event service {service:?} failed")]
    Notify {
        service: String,
        #[source]
        source: Cause,
    },

    /// Waiting for a notification failed.
    #[error("waiting on event service {service:?} failed")]
    Wait {
        service: String,
        #[source]
        source: Cause,
    },

    /// Listing the nodes of the machine failed.
    #[error("listing the nodes of run {run_id:?} failed")]
    NodeList {
        run_id: String,
        #[source]
        source: Cause,
    },
}

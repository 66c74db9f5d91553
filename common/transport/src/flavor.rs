//! Which iceoryx2 service type carries the transport. Every process of a run must use the
//! same one; the real processes always use [`Futex`], the IPC floor of `swarm bench` (the
//! processes' null work) measures [`Socket`] as a reference with `--flavor socket`
//! (docs/transport.md, "The trigger").

/// An iceoryx2 service type for the transport (sealed: [`Futex`] or [`Socket`]).
pub trait Flavor: sealed::Sealed + Send + 'static {
    #[doc(hidden)]
    type Service: iceoryx2::service::Service;
    /// Its name in reports: `"futex"` or `"socket"`.
    const NAME: &'static str;
}

/// iceoryx2's IPC service with a futex word as the event trigger (`futex::SwarmService`): a
/// notification to an awake listener and every poll are atomics, not system calls. The default.
#[derive(Debug, Clone, Copy, Default)]
pub struct Futex;

/// iceoryx2 0.10's stock `ipc::Service`, whose events travel over a Unix datagram socket
/// (a `sendto` per notification, two `recvfrom` per poll). Only for reference measurements.
#[derive(Debug, Clone, Copy, Default)]
pub struct Socket;

impl Flavor for Futex {
    type Service = super::futex::SwarmService;
    const NAME: &'static str = "futex";
}

impl Flavor for Socket {
    type Service = iceoryx2::service::ipc::Service;
    const NAME: &'static str = "socket";
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::Futex {}
    impl Sealed for super::Socket {}
}

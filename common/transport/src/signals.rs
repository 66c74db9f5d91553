//! SIGINT/SIGTERM while a process opens its ports.
//!
//! iceoryx2 0.10 installs its SIGINT/SIGTERM handler lazily, on the first *check* for a
//! termination request (a `WaitSet` wait, `Node::wait`), not when a node is created. Until
//! then either signal kills the process with the default action — in the middle of creating a
//! node or a service, whose half-made files no cleanup removes (an interrupted 100-UAV
//! start-up left them behind). So [`install`] puts the handler in place before the first
//! node exists, and every port opening asks [`requested`] first, so that an interrupted
//! start-up ends within one port instead of after all of them.
//!
//! iceoryx2's check *consumes* the signal; [`requested`] keeps it (sticky), so every later
//! check in this process answers the same.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

use iceoryx2_bb_posix::signal::SignalHandler;

/// A SIGINT/SIGTERM was seen by any check of this process.
static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Installs iceoryx2's SIGINT/SIGTERM handler (once per process). Both signals are blocked
/// meanwhile, so one that arrives during the installation stays pending and is caught by the
/// handler when they are unblocked — none is lost, and none kills the process half-way.
pub(crate) fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // SAFETY: plain sigset manipulation on a local set and this thread's signal mask.
        unsafe {
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGINT);
            libc::sigaddset(&mut set, libc::SIGTERM);
            let mut old: libc::sigset_t = std::mem::zeroed();
            libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old);
            // The first check creates the handler; while blocked it cannot consume a signal
            // that arrived now, but it may consume one caught earlier (a handler installed
            // by another path): `requested` keeps that one.
            requested();
            libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
        }
    });
}

/// Whether SIGINT or SIGTERM reached this process (after [`install`]). Takes iceoryx2's
/// global signal-handler mutex until a request was seen: for start-up, between steps and
/// before a sleep, not for hot loops.
pub(crate) fn requested() -> bool {
    if REQUESTED.load(Ordering::Relaxed) {
        return true;
    }
    if SignalHandler::termination_requested() {
        REQUESTED.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

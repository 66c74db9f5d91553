//! The iceoryx2 service type of the swarm: `ipc::Service` with a futex as the event trigger.
//!
//! iceoryx2 0.10's `ipc::Service` wakes a listener through a Unix datagram socket: every
//! notification is a `sendto` (a socket buffer allocated, the listener woken through epoll),
//! and every poll of a listener is a `recvfrom`, two per `try_wait` — even when the listener
//! is spinning on a core of its own and nothing needs to sleep. [`SwarmService`] keeps every
//! building block of `ipc::Service` (the same shared memory, connections, monitoring, the same
//! counting bit set of event ids in shared memory) and swaps only the trigger: one
//! [`FutexWord`] per listener, in the listener's shared event state.
//!
//! * notify: `swap(PENDING)`; only if the listener is asleep (`SLEEPING`), one `FUTEX_WAKE`;
//! * poll (`try_wait`): `swap(IDLE)`, no system call;
//! * wait with a timeout: announce `SLEEPING`, `FUTEX_WAIT` with a relative monotonic timeout
//!   (accurate to the scheduler, unlike the socket's 4 ms ticks), restore `IDLE` on the way out.
//!
//! There is one waiter per word (a listener owns its trigger) and any number of notifiers.
//! A notification is never lost: the notifier sets the event's bit before it touches the word
//! (iceoryx2's `EventImpl`), and the waiter clears the word before it drains the bits. The
//! trigger is not file-descriptor based, so these listeners cannot be attached to a `WaitSet`;
//! [`super::Waiter`] waits on the listener itself.

use core::fmt::Debug;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_bb_system_types::file_name::FileName;
use iceoryx2_bb_system_types::path::Path;
use iceoryx2_cal::dynamic_storage;
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    arc_sync_policy, bag, hash, monitoring, reactor, resizable_shared_memory, serialize, shared_memory, static_storage,
    zero_copy_connection,
};

/// No notification pending, the listener awake.
const IDLE: u32 = 0;
/// A notification arrived since the listener last looked.
const PENDING: u32 = 1;
/// The listener sleeps in `FUTEX_WAIT` (or is about to): a notifier must wake it.
const SLEEPING: u32 = 2;

/// The trigger's state in the listener's shared event storage: one futex word.
#[derive(Debug)]
#[repr(C)]
pub struct FutexWord {
    word: AtomicU32,
}

// SAFETY: a plain atomic integer, position-independent, valid in any process that maps it.
unsafe impl ZeroCopySend for FutexWord {}

type Storage = dynamic_storage::posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexWord>>;

/// The event mechanism of [`SwarmService`]: iceoryx2's counting bit set, woken by a futex.
pub type FutexEvent = EventImpl<RelocatableCountingBitSet, FutexWord, Storage, FutexNotify, FutexWait>;

/// `futex(2)` on a word in shared memory (no `FUTEX_PRIVATE_FLAG`: the word is shared between
/// processes). Returns the raw result and `errno`.
fn futex(word: &AtomicU32, op: libc::c_int, value: u32, timeout: Option<&libc::timespec>) -> (libc::c_long, i32) {
    let timeout = timeout.map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: `word` is a valid, aligned u32 for the duration of the call; the kernel only
    // reads it (FUTEX_WAIT) or uses its address as a key (FUTEX_WAKE).
    let r = unsafe { libc::syscall(libc::SYS_futex, word.as_ptr(), op, value, timeout, 0usize, 0u32) };
    let errno = if r < 0 {
        std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
    } else {
        0
    };
    (r, errno)
}

/// A pointer to one listener's word, in the listener's event storage. Whoever holds it is
/// owned by an iceoryx2 handle that keeps that storage mapped for as long as it exists.
#[derive(Debug)]
struct WordRef(NonNull<FutexWord>);

// SAFETY: the pointee is an atomic in shared memory, and every access to it is atomic.
unsafe impl Send for WordRef {}
// SAFETY: as above.
unsafe impl Sync for WordRef {}

impl WordRef {
    fn get(&self) -> &AtomicU32 {
        // SAFETY: the storage outlives this pointer (see the type's docs).
        unsafe { &self.0.as_ref().word }
    }
}

/// A notifier's view of one listener's word.
#[derive(Debug)]
pub struct FutexNotify {
    word: WordRef,
}

impl Abandonable for FutexNotify {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl HandlerInterface<RelocatableCountingBitSet, FutexWord, Storage> for FutexNotify {
    fn open(_name: &FileName, _config: &Configuration, mgmt: &FutexWord) -> Result<Self, NotifierOpenError> {
        Ok(Self {
            word: WordRef(NonNull::from(mgmt)),
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        let word = self.word.get();
        if word.swap(PENDING, Ordering::SeqCst) == SLEEPING {
            let (r, errno) = futex(word, libc::FUTEX_WAKE, 1, None);
            if r < 0 && errno != libc::EINTR {
                return Err(NotifierNotifyError::InternalFailure);
            }
        }
        Ok(())
    }
}

/// The listener's own word.
#[derive(Debug)]
pub struct FutexWait {
    word: WordRef,
}

impl Abandonable for FutexWait {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl FutexWait {
    /// Sleeps until a notification or `deadline` (never, if `None`). Leaves the word `IDLE`.
    fn sleep(&self, deadline: Option<Instant>) -> Result<(), ListenerWaitError> {
        let word = self.word.get();
        let outcome = loop {
            if word.swap(IDLE, Ordering::SeqCst) == PENDING {
                return Ok(());
            }
            if word
                .compare_exchange(IDLE, SLEEPING, Ordering::SeqCst, Ordering::SeqCst)
                .is_err()
            {
                continue; // a notifier got in between: take it on the next round
            }
            let timeout = match deadline {
                None => None,
                Some(d) => {
                    let left = d.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        break Ok(());
                    }
                    Some(libc::timespec {
                        tv_sec: left.as_secs() as libc::time_t,
                        tv_nsec: left.subsec_nanos() as libc::c_long,
                    })
                }
            };
            let (r, errno) = futex(word, libc::FUTEX_WAIT, SLEEPING, timeout.as_ref());
            match (r < 0).then_some(errno) {
                // woken, or the word had changed already: look again
                None | Some(libc::EAGAIN) => {}
                Some(libc::ETIMEDOUT) => break Ok(()),
                Some(libc::EINTR) => break Err(ListenerWaitError::InterruptSignal),
                Some(_) => break Err(ListenerWaitError::InternalFailure),
            }
        };
        // Still announced asleep: take it back (a notifier that set PENDING meanwhile stays).
        let _ = word.compare_exchange(SLEEPING, IDLE, Ordering::SeqCst, Ordering::SeqCst);
        outcome
    }
}

impl WaiterInterface<RelocatableCountingBitSet, FutexWord, Storage> for FutexWait {
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(_name: &FileName, _config: &Configuration) -> Result<bool, NamedConceptRemoveError> {
        // Nothing outside the event storage, which iceoryx2 removes itself.
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexWord>,
    ) -> Result<Self, ListenerCreateError> {
        let word = mgmt.write(FutexWord {
            word: AtomicU32::new(IDLE),
        });
        Ok(Self {
            word: WordRef(NonNull::from(&*word)),
        })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.word.get().swap(IDLE, Ordering::SeqCst);
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.sleep(Some(Instant::now() + timeout))
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.sleep(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        // Cleared before the caller drains the event bits: a notification after this sets
        // the word again and is seen by the next wait.
        self.try_wait()
    }
}

/// `iceoryx2::service::ipc::Service` with [`FutexEvent`] as its event mechanism; every other
/// building block is `ipc::Service`'s.
#[derive(Debug, Clone)]
pub struct SwarmService {}

impl iceoryx2::service::Service for SwarmService {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = FutexEvent;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<SwarmService> for SwarmService {}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(w: &FutexWord) -> (FutexNotify, FutexWait) {
        (
            FutexNotify {
                word: WordRef(NonNull::from(w)),
            },
            FutexWait {
                word: WordRef(NonNull::from(w)),
            },
        )
    }

    fn state(w: &FutexWord) -> u32 {
        w.word.load(Ordering::SeqCst)
    }

    #[test]
    fn a_notification_to_an_awake_listener_is_one_flag_and_a_poll_clears_it() {
        let w = FutexWord {
            word: AtomicU32::new(IDLE),
        };
        let (n, l) = pair(&w);
        n.notify().expect("notify");
        n.notify().expect("notify");
        assert_eq!(state(&w), PENDING, "notifications coalesce into one pending flag");
        l.try_wait().expect("try_wait");
        assert_eq!(state(&w), IDLE);
        // a pending notification ends a wait at once, whatever its timeout
        n.notify().expect("notify");
        let t = Instant::now();
        l.timed_wait(Duration::from_secs(10)).expect("wait");
        assert!(t.elapsed() < Duration::from_secs(1));
        assert_eq!(state(&w), IDLE);
    }

    #[test]
    fn a_wait_leaves_the_word_idle_however_it_ends() {
        let w = FutexWord {
            word: AtomicU32::new(IDLE),
        };
        let (n, l) = pair(&w);
        // timed out
        let t = Instant::now();
        l.timed_wait(Duration::from_millis(20)).expect("wait");
        let e = t.elapsed();
        assert!(e >= Duration::from_millis(20) && e < Duration::from_secs(2), "{e:?}");
        assert_eq!(state(&w), IDLE);
        // zero timeout
        l.timed_wait(Duration::ZERO).expect("wait");
        assert_eq!(state(&w), IDLE);
        // woken while asleep, from another thread
        std::thread::scope(|s| {
            let sleeper = s.spawn(|| {
                let t = Instant::now();
                l.timed_wait(Duration::from_secs(10)).expect("wait");
                t.elapsed()
            });
            while state(&w) != SLEEPING {
                std::thread::yield_now();
            }
            n.notify().expect("notify");
            let slept = sleeper.join().expect("sleeper");
            assert!(slept < Duration::from_secs(5), "the wake-up was lost: slept {slept:?}");
        });
        assert_eq!(state(&w), IDLE);
    }
}

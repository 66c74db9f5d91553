//! The pause link between a coordinator and a launcher on threads of one process.

use std::time::{Duration, Instant};

use super::*;
use crate::{Endpoint, Role, TransportConfig};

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

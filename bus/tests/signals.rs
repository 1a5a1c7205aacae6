//! A signal that is not a termination request does not end a wait as if it were one.
//! iceoryx2 catches SIGCONT, SIGTSTP, SIGUSR1 and more, and every caught signal cuts a sleep
//! short; a `fleet resume` (SIGCONT) after a stall of the coordinator used to end its run with
//! no results. A SIGTERM still ends the wait.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use bus::{Bus, BusError};
use msgs::RunId;
use nix::sys::pthread::{pthread_kill, pthread_self};
use nix::sys::signal::Signal;

mod common;

/// Long enough that a signal sent a few milliseconds in arrives while the wait sleeps.
const WAIT: Duration = Duration::from_millis(200);

#[test]
fn sigcont_cuts_a_wait_short_and_sigterm_ends_it() {
    let prefix = common::isolated_prefix("bs");
    let run = RunId::new("signal-test").expect("run id");
    let bus = Bus::new(&run, "waiter").expect("bus");
    let waiter = pthread_self();
    let (go, signal_now) = mpsc::channel::<Signal>();
    let sender = std::thread::spawn(move || {
        for signal in signal_now {
            std::thread::sleep(Duration::from_millis(20));
            // At this thread, not the process: the waiting thread is the one to interrupt.
            pthread_kill(waiter, signal).expect("signal sent");
        }
    });

    // A burst of SIGCONTs, one per wait: every wait returns Ok, some of them early.
    let mut early = 0;
    for _ in 0..5 {
        go.send(Signal::SIGCONT).expect("sender alive");
        let start = Instant::now();
        assert!(
            bus.wait(WAIT).is_ok(),
            "a SIGCONT ended the wait as a termination request"
        );
        early += usize::from(start.elapsed() < WAIT);
    }
    assert!(
        early > 0,
        "no SIGCONT interrupted a wait: the test shows nothing"
    );

    go.send(Signal::SIGTERM).expect("sender alive");
    let mut ended = None;
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(5) {
        if let Err(error) = bus.wait(WAIT) {
            ended = Some(error);
            break;
        }
    }
    assert!(
        matches!(ended, Some(BusError::Terminated)),
        "SIGTERM did not end the wait: {ended:?}"
    );
    drop(go);
    sender.join().expect("sender");
    drop(bus);
    common::remove_prefix_files(&prefix);
}

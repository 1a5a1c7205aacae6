//! A wait for a message returns, whatever is left of its timeout. iceoryx2's event wait is a
//! socket receive timeout of microsecond resolution, where zero means "forever"; a plant whose
//! tick deadline was passing just as it computed the time left (less than a microsecond) once
//! waited forever on a stalled agent (the 10 000-tick soak hung one run in four).

use std::sync::mpsc;
use std::time::Duration;

use bus::{Bus, FleetSizing, Topic};
use msgs::RunId;

mod common;

/// Far longer than any of the waits below; only a wait that never ends reaches it.
const HANG: Duration = Duration::from_secs(10);

#[test]
fn waits_shorter_than_a_microsecond_return() {
    let prefix = common::isolated_prefix("bw");
    let run = RunId::new("wait-test").expect("run id");
    let (done, finished) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let bus = Bus::new(&run, "waiter").expect("bus");
        let sizing = FleetSizing {
            vessels: 1,
            max_degree: 1,
        };
        let service = bus
            .create_service(&Topic::PlantTick, sizing)
            .expect("service");
        let subscriber = service.subscriber().expect("subscriber");
        for nanos in [0, 1, 500, 999, 1_000, 1_000_000] {
            let timeout = Duration::from_nanos(nanos);
            bus.wait_for_message(&subscriber, timeout).expect("wait");
            done.send(timeout).expect("report");
        }
    });
    for nanos in [0, 1, 500, 999, 1_000, 1_000_000] {
        let returned = finished.recv_timeout(HANG);
        assert_eq!(
            returned,
            Ok(Duration::from_nanos(nanos)),
            "a wait of {nanos} ns did not return"
        );
    }
    // Joined so that the node and its service are gone before the process ends.
    waiter.join().expect("waiter");
    common::remove_prefix_files(&prefix);
}

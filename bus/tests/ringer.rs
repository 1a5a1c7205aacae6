//! The plant's ringer (`bus::Ringer`) rings once per message, even when requests pile up during
//! a ring: a subscriber that counts one ring per message (see `ring_counts.rs`) sees them all.

use std::time::Duration;

use bus::{Bus, Topic};
use msgs::{RunId, VesselId};

mod common;

use common::{sent_ticks, trajectory};

/// The plant's ringer rings once per message even when requests pile up during a ring (they
/// are rung together): a subscriber that counts rings per message still sees every message.
#[test]
fn messages_rung_by_a_ringer_are_all_seen() {
    let prefix = common::isolated_prefix("br");
    let run = RunId::new("ringer-test").expect("run id");
    let sizing = common::two_vessels();
    {
        let coordinator = Bus::new(&run, "coordinator").expect("bus");
        let topic = Topic::Trajectory(VesselId::FIRST);
        let _created = coordinator.create_service(&topic, sizing).expect("service");
        let agents = Bus::new(&run, "agents").expect("bus");
        let service = agents.open_service(&topic, Duration::ZERO).expect("open");
        let mut publisher = service.publisher(64).expect("publisher");
        let subscriber = service.subscriber().expect("subscriber");
        let ringer = publisher.ringer().expect("ringer").expect("a waking topic");
        assert!(sent_ticks(&subscriber).is_empty());
        let mut seen = Vec::new();
        for round in 0..20u64 {
            // Several messages between two looks: their rings may be rung together.
            for tick in round * 3..round * 3 + 3 {
                publisher.publish(&trajectory(tick)).expect("publish");
                ringer.ring(tick);
            }
            let last = round * 3 + 2;
            while ringer.rung_ns(last).is_none() {
                std::thread::sleep(Duration::from_micros(200));
            }
            seen.extend(sent_ticks(&subscriber));
        }
        assert_eq!(seen, (0..60).collect::<Vec<_>>());
    }
    common::remove_prefix_files(&prefix);
}

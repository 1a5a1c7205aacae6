//! On a waking topic of one service without history, each message a receive gets counts for
//! one ring of the topic's bell, so a drain that received every rung message ends without an
//! empty receive. The count may lag behind the rings (an overflow, a message sent before the
//! subscriber connected), never run ahead: no message may be missed, whether sent after a
//! drain, between two receives, by a publisher that replaced another (a restarted process), or
//! after an overflow.

use std::time::Duration;

use bus::{Bus, Topic};
use msgs::agent_to_agent::Trajectory;
use msgs::{RunId, VesselId};

mod common;

use common::{sent_ticks, trajectory};

#[test]
fn a_drain_that_counts_its_messages_misses_none() {
    let prefix = common::isolated_prefix("bt");
    let run = RunId::new("count-test").expect("run id");
    let sizing = common::two_vessels();
    {
        let coordinator = Bus::new(&run, "coordinator").expect("bus");
        let topic = Topic::Trajectory(VesselId::FIRST);
        let _created = coordinator.create_service(&topic, sizing).expect("service");
        let agents = Bus::new(&run, "agents").expect("bus");
        let service = agents.open_service(&topic, Duration::ZERO).expect("open");
        let mut publisher = service.publisher(64).expect("publisher");
        let subscriber = service.subscriber().expect("subscriber");
        let send = |publisher: &mut bus::Publisher, tick: u64| {
            publisher.send(&trajectory(tick)).expect("send");
        };

        assert!(sent_ticks(&subscriber).is_empty());
        for tick in 1..=3 {
            send(&mut publisher, tick);
        }
        assert_eq!(sent_ticks(&subscriber), [1, 2, 3]);
        // The drain above counted three rings consumed: one more message is one more ring.
        send(&mut publisher, 4);
        assert_eq!(sent_ticks(&subscriber), [4]);
        send(&mut publisher, 5);
        send(&mut publisher, 6);
        assert_eq!(
            subscriber
                .receive::<Trajectory>()
                .expect("receive")
                .map(|m| m.expect("valid").sent_tick),
            Some(5)
        );
        send(&mut publisher, 7);
        assert_eq!(sent_ticks(&subscriber), [6, 7]);

        // A replaced publisher's last message, then its successor's.
        send(&mut publisher, 8);
        drop(publisher);
        let mut restarted = service.publisher(64).expect("publisher");
        send(&mut restarted, 9);
        assert_eq!(sent_ticks(&subscriber), [8, 9]);

        // Overflow drops the oldest; the count lags behind the rings, never ahead.
        let buffer = 64;
        for tick in 100..100 + buffer + 10 {
            send(&mut restarted, tick);
        }
        let kept = sent_ticks(&subscriber);
        assert_eq!(kept.last(), Some(&(100 + buffer + 9)));
        assert!(kept.len() <= buffer as usize, "{} kept", kept.len());
        send(&mut restarted, 1000);
        assert_eq!(sent_ticks(&subscriber), [1000]);
    }
    common::remove_prefix_files(&prefix);
}

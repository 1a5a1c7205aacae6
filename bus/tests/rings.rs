//! On a waking topic of one service, a receive asks iceoryx2 only when rings came that it has
//! not consumed (`ring_counts.rs` has the topics without history, where each message received
//! counts for one ring). On the control topic, which keeps a history, only an empty receive
//! says how far the rings are consumed. No message may be missed for it: not one sent after an
//! empty receive, not the history a late subscriber gets with the publisher's next send, and
//! not a restarted publisher's.

use std::time::Duration;

use bus::{Bus, Subscriber, Topic};
use msgs::coordinator_to_all::RunControl;
use msgs::RunId;

mod common;

fn received(subscriber: &Subscriber) -> Vec<u32> {
    let mut indices = Vec::new();
    while let Some(message) = subscriber.receive::<RunControl>().expect("receive") {
        match message.expect("valid message") {
            RunControl::FaultApplied { index } => indices.push(index),
            other => panic!("unexpected {other:?}"),
        }
    }
    indices
}

fn applied(index: u32) -> RunControl {
    RunControl::FaultApplied { index }
}

#[test]
fn a_receive_that_skips_until_a_ring_misses_no_message() {
    let prefix = common::isolated_prefix("br");
    let run = RunId::new("ring-test").expect("run id");
    let sizing = common::two_vessels();
    {
        let coordinator = Bus::new(&run, "coordinator").expect("bus");
        let control = coordinator
            .create_service(&Topic::Control, sizing)
            .expect("service");
        let mut publisher = control.publisher(64).expect("publisher");
        let agent = Bus::new(&run, "agent").expect("bus");
        let opened = agent
            .open_service(&Topic::Control, Duration::ZERO)
            .expect("open");
        let early = opened.subscriber().expect("subscriber");

        assert!(received(&early).is_empty());
        publisher.send(&applied(1)).expect("send");
        publisher.send(&applied(2)).expect("send");
        assert_eq!(received(&early), [1, 2], "sent after an empty receive");
        assert!(received(&early).is_empty());

        // The history (the last message) reaches a late subscriber with the next send.
        let late = opened.subscriber().expect("subscriber");
        let before_next_send = received(&late);
        publisher.send(&applied(3)).expect("send");
        let mut heard = before_next_send;
        heard.extend(received(&late));
        assert_eq!(heard, [2, 3], "the history, then the new message");
        assert_eq!(received(&early), [3]);

        // A publisher that replaces a dropped one (a restarted process) is heard.
        drop(publisher);
        let mut restarted = opened.publisher(64).expect("publisher");
        assert!(received(&early).is_empty());
        restarted.send(&applied(4)).expect("send");
        assert_eq!(received(&early), [4]);
        assert_eq!(received(&late), [4]);
    }
    common::remove_prefix_files(&prefix);
}

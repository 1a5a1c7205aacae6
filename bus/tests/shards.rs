//! A subscriber over the shards of a waking topic receives every message, in every shard,
//! whether its owner waits for wake-ups between receives (the plant's tick loop) or only
//! sleeps and polls (the plant before the first tick): its receive looks only at the shards a
//! wake-up announced, so a wake-up that nobody collected must not hide a message.

use std::time::Duration;

use bus::{Bus, FleetSizing, Shard, Topic};
use msgs::agent_to_plant::AgentToPlant;
use msgs::{RunId, VesselId};

mod common;

fn id(value: u64) -> VesselId {
    VesselId::new(value).expect("valid id")
}

fn ready_from(subscriber: &bus::Subscriber) -> Vec<u16> {
    let mut agents = Vec::new();
    while let Some(received) = subscriber.receive::<AgentToPlant>().expect("receive") {
        match received.expect("valid message") {
            AgentToPlant::Ready { agent } => agents.push(agent.get()),
            other => panic!("unexpected {other:?}"),
        }
    }
    agents.sort_unstable();
    agents
}

#[test]
fn every_shard_is_heard_whether_the_subscriber_waits_or_polls() {
    let prefix = common::isolated_prefix("bs");
    let run = RunId::new("shard-test").expect("run id");
    let vessels = [id(1), id(70), id(140)];
    let shards = Shard::covering(vessels);
    assert_eq!(shards.len(), 3, "ids 1, 70 and 140 lie in three shards");
    let sizing = FleetSizing {
        vessels: vessels.len(),
        max_degree: 1,
    };
    {
        let plant = Bus::new(&run, "plant").expect("bus");
        let handles: Vec<_> = shards
            .iter()
            .map(|shard| {
                plant
                    .create_service(&Topic::AgentToPlant(*shard), sizing)
                    .expect("service")
            })
            .collect();
        let answers = bus::Subscriber::over(&handles).expect("subscriber");
        let agents = Bus::new(&run, "agents").expect("bus");
        let mut publishers: Vec<_> = vessels
            .iter()
            .map(|vessel| {
                let service = agents
                    .open_service(&Topic::AgentToPlant(Shard::of(*vessel)), Duration::ZERO)
                    .expect("open");
                (*vessel, service.publisher(64).expect("publisher"), service)
            })
            .collect();
        let mut send = |index: usize| {
            let (agent, publisher, _) = &mut publishers[index];
            publisher
                .send(&AgentToPlant::Ready { agent: *agent })
                .expect("send");
        };

        // Before any wait, a receive looks everywhere.
        send(2);
        send(0);
        assert_eq!(ready_from(&answers), [1, 140]);

        // A wait collects the wake-up of the shard that was sent to.
        send(1);
        plant
            .wait_for_message(&answers, Duration::from_millis(100))
            .expect("wait");
        assert_eq!(ready_from(&answers), [70]);

        // No wait in between: the receive collects the wake-ups itself.
        send(0);
        send(2);
        assert_eq!(ready_from(&answers), [1, 140]);

        // Sent after the last wait: seen after the next wait, which its wake-up ends at once,
        // or by the receive after next when the caller only polls.
        plant
            .wait_for_message(&answers, Duration::from_millis(100))
            .expect("wait");
        send(1);
        let mut polled = ready_from(&answers);
        polled.extend(ready_from(&answers));
        assert_eq!(polled, [70]);
        send(2);
        let started = std::time::Instant::now();
        plant
            .wait_for_message(&answers, Duration::from_secs(5))
            .expect("wait");
        assert!(
            started.elapsed() < Duration::from_secs(1),
            "the wake-up was lost"
        );
        assert_eq!(ready_from(&answers), [140]);
    }
    common::remove_prefix_files(&prefix);
}

//! The agent's outgoing trajectories while a link fault lasts: held back a number of ticks
//! (`delay`), or lost with a probability (`drop`), on a seeded stream of the agent, so a
//! lockstep run with the same faults loses the same messages.

use std::collections::VecDeque;

use msgs::agent_to_agent::Trajectory;
use msgs::faults::LinkFault;
use msgs::VesselId;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Separates the agents' drop streams from the link and disturbance streams of the same seed.
const DROP_STREAM_OFFSET: u64 = 1 << 41;

/// A link fault and the ticks it covers, `from_tick..until_tick`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Window {
    fault: LinkFault,
    from_tick: u64,
    until_tick: u64,
}

#[derive(Debug)]
pub struct Outbox {
    windows: Vec<Window>,
    held: VecDeque<(u64, Trajectory)>,
    rng: ChaCha8Rng,
    pub dropped: u64,
    pub delayed: u64,
}

impl Outbox {
    pub fn new(seed: u64, agent: VesselId) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(DROP_STREAM_OFFSET + u64::from(agent.get()));
        Self {
            windows: Vec::new(),
            held: VecDeque::new(),
            rng,
            dropped: 0,
            delayed: 0,
        }
    }

    pub fn add_fault(&mut self, fault: LinkFault, from_tick: u64, until_tick: u64) {
        self.windows.push(Window {
            fault,
            from_tick,
            until_tick,
        });
    }

    /// Takes `trajectory`, sent at `tick`; what may go out now is in [`Outbox::due`].
    pub fn post(&mut self, tick: u64, trajectory: Trajectory) {
        self.windows.retain(|w| w.until_tick > tick);
        let mut extra_ticks = 0;
        for window in self.windows.iter().filter(|w| w.from_tick <= tick) {
            match window.fault {
                LinkFault::Drop { fraction } => {
                    if self.rng.random_bool(fraction) {
                        self.dropped += 1;
                        return;
                    }
                }
                LinkFault::Delay { extra_ticks: extra } => extra_ticks += u64::from(extra),
            }
        }
        if extra_ticks > 0 {
            self.delayed += 1;
        }
        // FIFO: a message never overtakes one held back before it.
        let release = self.held.back().map_or(tick + extra_ticks, |(last, _)| {
            (*last).max(tick + extra_ticks)
        });
        self.held.push_back((release, trajectory));
    }

    /// The messages whose release tick has come, in order.
    pub fn due(&mut self, tick: u64) -> impl Iterator<Item = Trajectory> + '_ {
        let count = self
            .held
            .iter()
            .take_while(|(release, _)| *release <= tick)
            .count();
        self.held.drain(..count).map(|(_, t)| t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trajectory(sent_tick: u64) -> Trajectory {
        Trajectory {
            sender: VesselId::new(2).expect("id"),
            sent_tick,
            published_ns: 0,
            state_dim: 1,
            states: vec![0.0],
        }
    }

    fn outbox() -> Outbox {
        Outbox::new(7, VesselId::new(2).expect("id"))
    }

    #[test]
    fn without_a_fault_every_message_goes_out_at_once() {
        let mut outbox = outbox();
        outbox.post(3, trajectory(3));
        assert_eq!(
            outbox.due(3).map(|t| t.sent_tick).collect::<Vec<_>>(),
            vec![3]
        );
    }

    #[test]
    fn a_delay_holds_messages_back_in_order_until_the_window_ends() {
        let mut outbox = outbox();
        outbox.add_fault(LinkFault::Delay { extra_ticks: 3 }, 10, 12);
        outbox.post(10, trajectory(10));
        outbox.post(11, trajectory(11));
        // After the window a message cannot overtake the held ones.
        outbox.post(12, trajectory(12));
        assert_eq!(outbox.due(12).count(), 0);
        assert_eq!(
            outbox.due(13).map(|t| t.sent_tick).collect::<Vec<_>>(),
            vec![10]
        );
        assert_eq!(
            outbox.due(14).map(|t| t.sent_tick).collect::<Vec<_>>(),
            vec![11, 12]
        );
        assert_eq!(outbox.delayed, 2);
    }

    #[test]
    fn drops_follow_the_fraction_and_the_seed() {
        let run = || {
            let mut outbox = outbox();
            outbox.add_fault(LinkFault::Drop { fraction: 0.5 }, 0, 1000);
            let sent: Vec<u64> = (0..1000)
                .filter_map(|tick| {
                    outbox.post(tick, trajectory(tick));
                    outbox.due(tick).next().map(|t| t.sent_tick)
                })
                .collect();
            (sent, outbox.dropped)
        };
        let (sent, dropped) = run();
        assert_eq!(sent.len() as u64 + dropped, 1000);
        assert!((400..600).contains(&dropped), "{dropped} of 1000 dropped");
        assert_eq!(run().0, sent, "same seed, same losses");
        let mut never = outbox();
        never.add_fault(LinkFault::Drop { fraction: 0.0 }, 0, 10);
        never.post(1, trajectory(1));
        assert_eq!(never.due(1).count(), 1);
    }
}

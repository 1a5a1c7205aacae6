//! The delay-injecting inbox: neighbours' trajectories become visible `tau` ticks after they
//! were sent, `tau` drawn per message from the link's delay model on a seeded stream of that
//! link, and never out of order (a message is never delivered before an earlier one).

use std::collections::VecDeque;

use msgs::agent_to_agent::TrajectoryStates;
use msgs::coordinator_to_all::DelaySetup;
use msgs::VesselId;
use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Separates link streams from the plant's per-vessel streams of the same seed.
const LINK_STREAM_OFFSET: u64 = 1 << 40;

/// The random stream of link `from -> to` for `seed`.
pub fn link_rng(seed: u64, from: VesselId, to: VesselId) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(LINK_STREAM_OFFSET + (u64::from(from.get()) << 16) + u64::from(to.get()));
    rng
}

/// A broadcast that has been delivered.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivered {
    pub sent_tick: u64,
    pub states: Vec<DVector<f64>>,
}

impl Delivered {
    /// A new delivered broadcast holding `trajectory`'s states.
    pub fn of(trajectory: &impl TrajectoryStates) -> Self {
        let mut delivered = Self {
            sent_tick: 0,
            states: Vec::new(),
        };
        delivered.overwrite_with(trajectory);
        delivered
    }
}

impl Delivered {
    /// Overwrites `self` with `trajectory`, reusing the state vectors already there (a fleet's
    /// agents receive a few trajectories a tick each; allocating every state of each was a
    /// visible part of an agent's tick in 100-agent fleets).
    fn overwrite_with(&mut self, trajectory: &impl TrajectoryStates) {
        self.sent_tick = trajectory.sent_tick();
        let (count, dim) = trajectory.shape();
        self.states.resize_with(count, || DVector::zeros(dim));
        for (k, state) in self.states.iter_mut().enumerate() {
            if state.len() != dim {
                *state = DVector::zeros(dim);
            }
            trajectory.copy_state(k, state.as_mut_slice());
        }
    }
}

/// Delivered broadcasts kept per link for reuse: one being read, a few in flight.
const SPARE_BROADCASTS: usize = 4;

/// One incoming link.
#[derive(Debug)]
pub struct DelayLine {
    delay: DelaySetup,
    rng: ChaCha8Rng,
    in_flight: VecDeque<(u64, Delivered)>,
    last_delivery_tick: u64,
    latest: Option<Delivered>,
    /// Replaced broadcasts, whose vectors the next ones reuse.
    spare: Vec<Delivered>,
}

impl DelayLine {
    pub fn new(delay: DelaySetup, rng: ChaCha8Rng) -> Self {
        Self {
            delay,
            rng,
            in_flight: VecDeque::new(),
            last_delivery_tick: 0,
            latest: None,
            spare: Vec::with_capacity(SPARE_BROADCASTS),
        }
    }

    /// Seeds the slot with what is known before the neighbour's first broadcast (delivered now).
    pub fn seed(&mut self, initial: Delivered) {
        self.latest = Some(initial);
    }

    fn draw_delay(&mut self) -> u64 {
        match self.delay {
            DelaySetup::Fixed { ticks } => u64::from(ticks),
            DelaySetup::Uniform {
                min_ticks,
                max_ticks,
            } => u64::from(self.rng.random_range(min_ticks..=max_ticks)),
        }
    }

    /// Accepts a broadcast sent at `trajectory.sent_tick`; it is delivered `tau` ticks later.
    pub fn push(&mut self, trajectory: &impl TrajectoryStates) {
        let tau = self.draw_delay();
        // FIFO: a message never overtakes an earlier one on the same link.
        let delivery_tick = (trajectory.sent_tick() + tau).max(self.last_delivery_tick);
        self.last_delivery_tick = delivery_tick;
        let message = match self.spare.pop() {
            Some(mut reused) => {
                reused.overwrite_with(trajectory);
                reused
            }
            None => Delivered::of(trajectory),
        };
        self.in_flight.push_back((delivery_tick, message));
    }

    /// Makes `message` the latest; the one it replaces is kept for reuse.
    fn make_latest(&mut self, message: Delivered) {
        if let Some(old) = self.latest.replace(message) {
            if self.spare.len() < SPARE_BROADCASTS {
                self.spare.push(old);
            }
        }
    }

    /// Makes `message` the latest delivered broadcast now (real time: the wall-clock line
    /// `wall_inbox::WallLine` has already delayed it).
    pub fn deliver(&mut self, message: Delivered) {
        self.make_latest(message);
    }

    /// Delivers everything due by `tick`; returns how many messages were delivered.
    pub fn deliver_up_to(&mut self, tick: u64) -> u64 {
        let mut delivered = 0;
        while self.in_flight.front().is_some_and(|(due, _)| *due <= tick) {
            if let Some((_, message)) = self.in_flight.pop_front() {
                self.make_latest(message);
                delivered += 1;
            }
        }
        delivered
    }

    /// The most recent delivered broadcast.
    pub fn latest(&self) -> Option<&Delivered> {
        self.latest.as_ref()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use msgs::agent_to_agent::Trajectory;

    pub(crate) fn id(value: u64) -> VesselId {
        VesselId::new(value).expect("valid id")
    }

    /// A one-state broadcast from vessel 2 whose state is its tick.
    pub(crate) fn message(sent_tick: u64) -> Trajectory {
        Trajectory {
            sender: id(2),
            sent_tick,
            published_ns: 0,
            state_dim: 1,
            states: vec![sent_tick as f64],
        }
    }

    /// Reused broadcasts carry the new message exactly, whatever their old length or dimension.
    #[test]
    fn reused_broadcasts_hold_the_new_message() {
        let mut line = DelayLine::new(DelaySetup::Fixed { ticks: 0 }, link_rng(0, id(2), id(1)));
        let shapes: [(u32, usize); 5] = [(2, 3), (2, 5), (3, 2), (2, 1), (2, 4)];
        for (tick, (dim, len)) in shapes.into_iter().enumerate() {
            let states: Vec<f64> = (0..dim as usize * len)
                .map(|i| (tick * 100 + i) as f64)
                .collect();
            let trajectory = Trajectory {
                sender: id(2),
                sent_tick: tick as u64,
                published_ns: 0,
                state_dim: dim,
                states,
            };
            // Every other message read in place, as the agent reads them off the bus.
            let bytes = msgs::encode(&trajectory);
            if tick % 2 == 0 {
                line.push(&trajectory);
            } else {
                let view: msgs::agent_to_agent::TrajectoryView =
                    msgs::decode(&bytes).expect("decodes in place");
                line.push(&view);
            }
            assert_eq!(line.deliver_up_to(tick as u64), 1);
            let expected = Delivered {
                sent_tick: tick as u64,
                states: trajectory
                    .states
                    .chunks(dim as usize)
                    .map(DVector::from_column_slice)
                    .collect(),
            };
            assert_eq!(line.latest(), Some(&expected));
        }
    }

    #[test]
    fn fixed_delay_of_one_is_the_next_tick() {
        let mut line = DelayLine::new(DelaySetup::Fixed { ticks: 1 }, link_rng(0, id(2), id(1)));
        line.push(&message(4));
        assert_eq!(line.deliver_up_to(4), 0);
        assert_eq!(line.deliver_up_to(5), 1);
        assert_eq!(line.latest().map(|d| d.sent_tick), Some(4));
    }

    #[test]
    fn uniform_delays_stay_in_range_in_order_and_reproducible() {
        let run = |seed| {
            let mut line = DelayLine::new(
                DelaySetup::Uniform {
                    min_ticks: 1,
                    max_ticks: 3,
                },
                link_rng(seed, id(2), id(1)),
            );
            let mut seen = Vec::new();
            for tick in 0..200 {
                line.push(&message(tick));
                line.deliver_up_to(tick);
                seen.push(line.latest().map(|d| d.sent_tick));
            }
            seen
        };
        let first = run(9);
        assert_eq!(first, run(9));
        assert_ne!(first, run(10));
        let mut previous = None;
        for (tick, sent) in first.iter().enumerate() {
            if let Some(sent) = sent {
                let age = tick as u64 - sent;
                assert!((1..=3).contains(&age), "age {age} at tick {tick}");
                assert!(previous <= Some(*sent), "out of order at tick {tick}");
            }
            previous = *sent;
        }
    }
}

//! Real time: neighbours' trajectories delayed in wall-clock time (docs/REALTIME.md).
//!
//! A trajectory published at wall time `t` becomes visible at `t + tau T / S`, `tau`
//! drawn per message from the link's delay model in ticks: `fixed` as it is, `uniform`
//! continuously in `[min_ticks, max_ticks]` (not rounded to whole ticks), on the link's seeded
//! stream. Deliveries never go out of order. What is due is handed to the link's
//! [`DelayLine`](crate::inbox::DelayLine), which the controller reads as in lockstep.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use msgs::agent_to_agent::TrajectoryStates;
use msgs::coordinator_to_all::DelaySetup;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::inbox::Delivered;

#[derive(Debug)]
pub struct WallLine {
    delay: DelaySetup,
    rng: ChaCha8Rng,
    /// One tick of wall time, `T / S`.
    period: Duration,
    in_flight: VecDeque<(Instant, Delivered)>,
    last_due: Option<Instant>,
}

impl WallLine {
    pub fn new(delay: DelaySetup, rng: ChaCha8Rng, period: Duration) -> Self {
        Self {
            delay,
            rng,
            period,
            in_flight: VecDeque::new(),
            last_due: None,
        }
    }

    /// The delay of the next message, in ticks (fractional for a uniform link).
    fn draw_ticks(&mut self) -> f64 {
        match self.delay {
            DelaySetup::Fixed { ticks } => f64::from(ticks),
            DelaySetup::Uniform {
                min_ticks,
                max_ticks,
            } if min_ticks < max_ticks => self
                .rng
                .random_range(f64::from(min_ticks)..f64::from(max_ticks)),
            DelaySetup::Uniform { min_ticks, .. } => f64::from(min_ticks),
        }
    }

    /// Accepts a trajectory its sender published at `published`.
    pub fn push(&mut self, trajectory: &impl TrajectoryStates, published: Instant) {
        let delay = self.period.mul_f64(self.draw_ticks());
        // FIFO: a message never overtakes an earlier one on the same link.
        let due = self
            .last_due
            .map_or(published + delay, |last| (published + delay).max(last));
        self.last_due = Some(due);
        self.in_flight.push_back((due, Delivered::of(trajectory)));
    }

    /// Hands every message due by `now` to `deliver`, oldest first; returns how many. A
    /// message sent at a tick after `measured_tick`, the tick of the measurement the receiver
    /// acts on, waits (with those behind it) until the receiver has a measurement that recent:
    /// a plan from the receiver's future is no plan it can use, and it comes only when the
    /// receiver lags the plant (an agent of a busy group, docs/ARCHITECTURE.md).
    pub fn deliver_due(
        &mut self,
        (now, measured_tick): (Instant, u64),
        mut deliver: impl FnMut(Delivered),
    ) -> u64 {
        let mut delivered = 0;
        let is_due = |(due, message): &(Instant, Delivered)| {
            *due <= now && message.sent_tick <= measured_tick
        };
        while self.in_flight.front().is_some_and(is_due) {
            if let Some((_, message)) = self.in_flight.pop_front() {
                deliver(message);
                delivered += 1;
            }
        }
        delivered
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inbox::link_rng;
    use crate::inbox::tests::{id, message};

    const PERIOD: Duration = Duration::from_millis(100);

    #[test]
    fn a_fixed_delay_is_that_many_periods_of_wall_time() {
        let mut line = WallLine::new(
            DelaySetup::Fixed { ticks: 2 },
            link_rng(0, id(2), id(1)),
            PERIOD,
        );
        let t = Instant::now();
        line.push(&message(4), t);
        let mut seen = Vec::new();
        assert_eq!(
            line.deliver_due((t + Duration::from_millis(199), u64::MAX), |d| seen.push(d)),
            0
        );
        assert_eq!(
            line.deliver_due((t + Duration::from_millis(200), u64::MAX), |d| seen.push(d)),
            1
        );
        assert_eq!(seen[0].sent_tick, 4);
    }

    #[test]
    fn a_plan_from_the_receivers_future_waits_for_a_measurement_that_recent() {
        let mut line = WallLine::new(
            DelaySetup::Fixed { ticks: 1 },
            link_rng(0, id(2), id(1)),
            PERIOD,
        );
        let t = Instant::now();
        line.push(&message(2), t);
        line.push(&message(3), t);
        let later = t + Duration::from_secs(1);
        let mut seen = Vec::new();
        // Due on the wall clock, but the receiver still acts on tick 1's measurement.
        assert_eq!(line.deliver_due((later, 1), |d| seen.push(d.sent_tick)), 0);
        assert_eq!(line.deliver_due((later, 2), |d| seen.push(d.sent_tick)), 1);
        assert_eq!(line.deliver_due((later, 3), |d| seen.push(d.sent_tick)), 1);
        assert_eq!(seen, [2, 3]);
    }

    #[test]
    fn uniform_delays_are_continuous_in_range_in_order_and_reproducible() {
        let draw = |seed| {
            let mut line = WallLine::new(
                DelaySetup::Uniform {
                    min_ticks: 1,
                    max_ticks: 3,
                },
                link_rng(seed, id(2), id(1)),
                PERIOD,
            );
            (0..200).map(|_| line.draw_ticks()).collect::<Vec<f64>>()
        };
        let ticks = draw(9);
        assert_eq!(ticks, draw(9));
        assert_ne!(ticks, draw(10));
        assert!(ticks.iter().all(|t| (1.0..3.0).contains(t)));
        assert!(
            ticks.iter().any(|t| t.fract() != 0.0),
            "not rounded to ticks"
        );
        // FIFO on the wall clock.
        let mut line = WallLine::new(
            DelaySetup::Uniform {
                min_ticks: 1,
                max_ticks: 3,
            },
            link_rng(9, id(2), id(1)),
            PERIOD,
        );
        let t = Instant::now();
        for k in 0..50 {
            line.push(&message(k), t + Duration::from_millis(10 * k));
        }
        let mut sent = Vec::new();
        line.deliver_due((t + Duration::from_secs(60), u64::MAX), |d| {
            sent.push(d.sent_tick)
        });
        assert_eq!(sent, (0..50).collect::<Vec<_>>());
    }
}

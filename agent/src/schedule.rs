//! When an agent computes.
//!
//! A periodic agent computes at every tick. A self-triggered agent computes
//! at an instant it chose itself and hands the plant the inputs up to its next instant; between
//! instants it neither computes nor broadcasts. Both are the same schedule: after computing at
//! tick `t` with a plan covering `hold` ticks, the next instant is `t + hold`. The real-time mode
//! of a later issue maps these instants to the agent's own wall-clock timer.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    next_instant: u64,
}

impl Default for Schedule {
    fn default() -> Self {
        Self::new()
    }
}

impl Schedule {
    /// The first instant is tick 0 (Algorithm 2 step 1 and Algorithm 1 start at `t_0`).
    pub fn new() -> Self {
        Self { next_instant: 0 }
    }

    /// Whether the agent computes at `tick`. A tick past the planned instant (the agent was
    /// stalled) is due too, so a late agent catches up instead of skipping forever.
    pub fn is_due(&self, tick: u64) -> bool {
        tick >= self.next_instant
    }

    /// Records a computation at `tick` whose plan covers `hold_ticks` ticks (at least one).
    pub fn computed(&mut self, tick: u64, hold_ticks: u64) {
        self.next_instant = tick + hold_ticks.max(1);
    }

    pub fn next_instant(&self) -> u64 {
        self.next_instant
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_agents_compute_every_tick() {
        let mut schedule = Schedule::new();
        for tick in 0..5 {
            assert!(schedule.is_due(tick));
            schedule.computed(tick, 1);
        }
    }

    #[test]
    fn self_triggered_agents_sleep_until_their_instant() {
        let mut schedule = Schedule::new();
        schedule.computed(0, 3);
        assert!(!schedule.is_due(1) && !schedule.is_due(2));
        assert!(schedule.is_due(3));
    }
}

//! Real time: an agent's own timer (docs/REALTIME.md).
//!
//! Instant `n` is at plant time `offset + n T / (1 + drift 1e-6) + j_n` after the plant's
//! tick 0, `j_n` uniform in `[0, jitter]` (a timer fires late, never early), realised as that
//! over the time scale `S` of wall time. `j_n` is a pure function of the seed, the vessel and
//! `n` (the stream is seeked to `n`), so the same scenario draws the same jitters whatever the
//! agent skipped.

use std::time::{Duration, Instant};

use msgs::clock::AgentClockSetup;
use msgs::VesselId;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Separates the agents' clock streams from the plant's per-vessel streams and the links'.
const CLOCK_STREAM_OFFSET: u64 = 1 << 41;

#[derive(Debug, Clone)]
pub struct OwnClock {
    /// Wall-clock instant of the plant's tick 0, as this agent saw it.
    start: Instant,
    offset_s: f64,
    period_s: f64,
    jitter_s: f64,
    rng: ChaCha8Rng,
}

impl OwnClock {
    /// `sampling_period_s`: `T`; `start`: when the plant's tick 0 was published.
    pub fn new(
        setup: &AgentClockSetup,
        (seed, vessel): (u64, VesselId),
        sampling_period_s: f64,
        start: Instant,
    ) -> Self {
        let scale = setup.clock.time_scale;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(CLOCK_STREAM_OFFSET + u64::from(vessel.get()));
        Self {
            start,
            offset_s: setup.offset_ms / 1000.0 / scale,
            period_s: sampling_period_s / (1.0 + setup.drift_ppm * 1e-6) / scale,
            jitter_s: setup.jitter_ms / 1000.0 / scale,
            rng,
        }
    }

    /// The jitter of instant `n`, in `[0, 1)` of the jitter bound.
    fn jitter_fraction(&mut self, n: u64) -> f64 {
        // Two 32-bit words per instant: one u64 draw.
        self.rng.set_word_pos(u128::from(n) * 2);
        (self.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Seconds of wall time from the plant's tick 0 to instant `n`.
    pub fn seconds(&mut self, n: u64) -> f64 {
        self.offset_s + n as f64 * self.period_s + self.jitter_s * self.jitter_fraction(n)
    }

    /// Wall-clock time of instant `n`.
    pub fn instant(&mut self, n: u64) -> Instant {
        self.start + Duration::from_secs_f64(self.seconds(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock(offset_ms: f64, drift_ppm: f64, jitter_ms: f64) -> OwnClock {
        let setup = AgentClockSetup::realtime(10.0, (offset_ms, drift_ppm, jitter_ms));
        let vessel = VesselId::new(3).expect("valid");
        OwnClock::new(&setup, (7, vessel), 1.0, Instant::now())
    }

    #[test]
    fn offset_and_drift_scale_with_the_time_scale() {
        let mut c = clock(200.0, 0.0, 0.0);
        assert!((c.seconds(0) - 0.02).abs() < 1e-12);
        assert!((c.seconds(10) - 1.02).abs() < 1e-12);
        // 1e5 ppm fast: the period is T / 1.1.
        let mut fast = clock(0.0, 1e5, 0.0);
        assert!((fast.seconds(11) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn jitter_is_late_bounded_reproducible_and_independent_of_order() {
        let mut c = clock(0.0, 0.0, 50.0);
        let forward: Vec<f64> = (0..100).map(|n| c.seconds(n) - n as f64 * 0.1).collect();
        assert!(forward.iter().all(|j| (0.0..0.005).contains(j)));
        assert!(forward.iter().any(|j| *j > 0.001), "some jitter drawn");
        let mut again = clock(0.0, 0.0, 50.0);
        assert_eq!(again.seconds(57) - 57.0 * 0.1, forward[57]);
    }
}

//! The clock of a run on the wire: lockstep or real time, the time scale, each agent's own
//! timer (offset, drift, jitter), and what the plant measures of its own period in real time.
//! See docs/REALTIME.md.

use serde::{Deserialize, Serialize};

use crate::codec::{check_finite, ValidationError};
use crate::ids::VesselId;

/// Largest `|drift_ppm|` accepted (10 %: beyond that the agent is another controller).
pub const MAX_DRIFT_PPM: f64 = 1e5;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ClockModeSetup {
    /// Every tick waits for every answer (or the tick deadline): deterministic.
    Lockstep,
    /// The plant ticks every `T / time_scale` seconds of wall time; agents run on own timers.
    Realtime,
}

/// How time runs in this run (the plant's part; also in every agent's part).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClockSetup {
    pub mode: ClockModeSetup,
    /// Real time only: wall seconds per tick are `sampling_period_s / time_scale`.
    pub time_scale: f64,
}

/// One agent's own timer in real time. Milliseconds are of plant (simulated) time, realised as
/// `ms / time_scale` of wall time, so a scenario means the same experiment at any time scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentClockSetup {
    pub clock: ClockSetup,
    /// Phase of the agent's first instant after the plant's tick 0, >= 0.
    pub offset_ms: f64,
    /// The agent's clock runs fast (> 0) or slow (< 0): its period is `T / (1 + drift 1e-6)`.
    pub drift_ppm: f64,
    /// Each instant fires late by a uniform draw in `[0, jitter_ms]` (the agent's own stream).
    pub jitter_ms: f64,
}

impl ClockSetup {
    /// Lockstep with a time scale of one: what every run did before real time existed.
    pub const LOCKSTEP: ClockSetup = ClockSetup {
        mode: ClockModeSetup::Lockstep,
        time_scale: 1.0,
    };

    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        check_finite("clock.time_scale", [self.time_scale])?;
        if self.time_scale > 0.0 {
            Ok(())
        } else {
            Err(ValidationError::new("clock.time_scale", "must be > 0"))
        }
    }
}

impl AgentClockSetup {
    /// A real-time clock at `time_scale` with this agent's `(offset_ms, drift_ppm, jitter_ms)`.
    pub fn realtime(time_scale: f64, (offset_ms, drift_ppm, jitter_ms): (f64, f64, f64)) -> Self {
        Self {
            clock: ClockSetup {
                mode: ClockModeSetup::Realtime,
                time_scale,
            },
            offset_ms,
            drift_ppm,
            jitter_ms,
        }
    }

    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        self.clock.check()?;
        check_finite(
            "clock.agent",
            [self.offset_ms, self.drift_ppm, self.jitter_ms],
        )?;
        if self.offset_ms < 0.0 || self.jitter_ms < 0.0 {
            return Err(ValidationError::new(
                "clock.agent",
                "offset_ms and jitter_ms must be >= 0",
            ));
        }
        if self.drift_ppm.abs() > MAX_DRIFT_PPM {
            return Err(ValidationError::new(
                "clock.drift_ppm",
                format!("|drift_ppm| must be <= {MAX_DRIFT_PPM}"),
            ));
        }
        Ok(())
    }
}

/// Real time: when the plant published a tick and when each vessel's answer reached it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TickTiming {
    pub tick: u64,
    /// Wall-clock time between the tick's instant `start + tick T / S` and its publication
    /// (the message is in every agent's queue).
    pub lateness_us: u64,
    /// From the tick's instant until every agent asleep on the tick had been woken (the tick
    /// bell's ring returned): a ring wakes the sleepers one by one, and those woken first run
    /// meanwhile. `None`: the ring had not returned when the tick ended.
    pub woken_us: Option<u64>,
    /// The last answer of each vessel that reached the plant during this tick (none: absent).
    pub answers: Vec<AnswerTiming>,
}

/// The CPU time a process used in all (`getrusage`), in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CpuTime {
    pub user_us: u64,
    pub system_us: u64,
}

impl CpuTime {
    pub fn total_us(&self) -> u64 {
        self.user_us.saturating_add(self.system_us)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AnswerTiming {
    pub vessel: VesselId,
    /// The plant tick whose measurement the agent used.
    pub measured_tick: u64,
    /// Wall-clock time from this tick's instant to the answer's arrival.
    pub arrival_us: u64,
    /// `false`: an empty answer (the agent did not compute: it holds its plan).
    pub computed: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agent(offset_ms: f64, drift_ppm: f64, jitter_ms: f64) -> AgentClockSetup {
        AgentClockSetup::realtime(10.0, (offset_ms, drift_ppm, jitter_ms))
    }

    #[test]
    fn agent_clocks_are_checked() {
        assert!(agent(5.0, -200.0, 1.0).check().is_ok());
        assert!(agent(-1.0, 0.0, 0.0).check().is_err());
        assert!(agent(0.0, 0.0, -1.0).check().is_err());
        assert!(agent(0.0, 2e5, 0.0).check().is_err());
        assert!(agent(f64::NAN, 0.0, 0.0).check().is_err());
        let mut zero_scale = agent(0.0, 0.0, 0.0);
        zero_scale.clock.time_scale = 0.0;
        assert!(zero_scale.check().is_err());
    }
}

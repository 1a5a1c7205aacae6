//! `[clock]` and each vessel's `[vessel.clock]`: lockstep or real time, the time scale, and
//! every agent's own timer (docs/REALTIME.md).

use std::collections::BTreeMap;

use crate::error::FieldError;
use crate::limits::{
    DEFAULT_TICK_DEADLINE_MS, MAX_DRIFT_PPM, MAX_OFFSET_PERIODS, MAX_TICK_DEADLINE_MS,
    MAX_TIME_SCALE, MIN_REALTIME_PERIOD_MS, MIN_TICK_DEADLINE_MS, MIN_TIME_SCALE,
};
use crate::raw::{RawAgentClock, RawClock, RawClockMode, RawVessel};
use crate::types::{AgentClock, ClockConfig, ClockMode};
use crate::validate::{in_range, positive};

/// Validates the clock; real-time settings are checked in lockstep too (a file that is wrong
/// for `--clock realtime` is wrong).
pub(super) fn build(
    raw: &RawClock,
    vessels: &[RawVessel],
    sampling_period_s: f64,
) -> Result<ClockConfig, FieldError> {
    let deadline = raw.tick_deadline_ms.unwrap_or(DEFAULT_TICK_DEADLINE_MS);
    let tick_deadline_ms = in_range(
        deadline,
        MIN_TICK_DEADLINE_MS,
        MAX_TICK_DEADLINE_MS,
        "clock.tick_deadline_ms",
    )?;
    let mode = match raw.mode {
        RawClockMode::Lockstep => ClockMode::Lockstep,
        RawClockMode::Realtime => ClockMode::Realtime,
    };
    let time_scale = positive(raw.time_scale.unwrap_or(1.0), "clock.time_scale")?;
    kind::section::real_in_range(
        time_scale,
        (MIN_TIME_SCALE, MAX_TIME_SCALE),
        "(simulated seconds per wall second)",
        "clock.time_scale",
    )?;
    let period_ms = sampling_period_s * 1000.0 / time_scale;
    if period_ms < MIN_REALTIME_PERIOD_MS {
        return Err(FieldError::new(
            "clock.time_scale",
            format!(
                "is {time_scale}: a tick would last {period_ms} ms of wall time, \
                 at least {MIN_REALTIME_PERIOD_MS} ms are needed"
            ),
        ));
    }
    let period = sampling_period_s * 1000.0;
    let defaults = RawAgentClock::default();
    let agent = agent_clock(&raw.agent(), &defaults, period, "clock", "")?;
    let mut vessel_clocks = BTreeMap::new();
    for (index, vessel) in vessels.iter().enumerate() {
        if let Some(own) = &vessel.clock {
            let path = format!("vessel[{index}].clock");
            let who = format!("vessel {}: ", vessel.id);
            let merged = agent_clock(own, &raw.agent(), period, &path, &who)?;
            vessel_clocks.insert(vessel.id, merged);
        }
    }
    Ok(ClockConfig {
        mode,
        tick_deadline_ms,
        time_scale,
        agent,
        vessel_clocks,
    })
}

/// `own`'s fields, each falling back to `fallback`'s, then to zero; `period_ms` is T in ms.
fn agent_clock(
    own: &RawAgentClock,
    fallback: &RawAgentClock,
    period_ms: f64,
    path: &str,
    who: &str,
) -> Result<AgentClock, FieldError> {
    let pick = |a: Option<f64>, b: Option<f64>| a.or(b).unwrap_or(0.0);
    let clock = AgentClock {
        offset_ms: pick(own.offset_ms, fallback.offset_ms),
        drift_ppm: pick(own.drift_ppm, fallback.drift_ppm),
        jitter_ms: pick(own.jitter_ms, fallback.jitter_ms),
    };
    let fail = |field: &str, reason: String| {
        Err(FieldError::new(
            format!("{path}.{field}"),
            format!("{who}{reason}"),
        ))
    };
    let max_offset = MAX_OFFSET_PERIODS * period_ms;
    if !(0.0..=max_offset).contains(&clock.offset_ms) {
        let reason = format!(
            "is {}, must be in 0..={max_offset} ({MAX_OFFSET_PERIODS} periods)",
            clock.offset_ms
        );
        return fail("offset_ms", reason);
    }
    if clock.drift_ppm.is_nan() || clock.drift_ppm.abs() > MAX_DRIFT_PPM {
        let reason = format!(
            "is {}, |drift_ppm| must be <= {MAX_DRIFT_PPM}",
            clock.drift_ppm
        );
        return fail("drift_ppm", reason);
    }
    // A jitter of a whole period would let instants overtake each other.
    if !(clock.jitter_ms >= 0.0 && clock.jitter_ms < period_ms) {
        let reason = format!(
            "is {}, must be >= 0 and below the sampling period ({period_ms} ms)",
            clock.jitter_ms
        );
        return fail("jitter_ms", reason);
    }
    Ok(clock)
}

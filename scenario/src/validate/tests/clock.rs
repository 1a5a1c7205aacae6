//! `[clock]` in real time and `[vessel.clock]`; the command line's clock overrides.

use std::path::Path;

use super::{edited, fails, load, VALID};
use crate::{load_str_with, AgentClock, ClockMode, Overrides};

const LOCKSTEP: &str = "mode = \"lockstep\"";

#[test]
fn realtime_clock_with_defaults_and_a_vessel_override() {
    let text = edited(
        LOCKSTEP,
        "mode = \"realtime\"\ntime_scale = 10\noffset_ms = 20.0\njitter_ms = 5.0",
    )
    .replacen(
        "id = 3\n",
        "id = 3\nclock = { offset_ms = 300.0, drift_ppm = -500.0 }\n",
        1,
    );
    let s = load(&text).expect("valid");
    assert_eq!(s.clock.mode, ClockMode::Realtime);
    assert_eq!(s.clock.time_scale, 10.0);
    let default = AgentClock {
        offset_ms: 20.0,
        drift_ppm: 0.0,
        jitter_ms: 5.0,
    };
    assert_eq!(s.clock.agent_clock(1), default);
    // Field by field: vessel 3 keeps the fleet's jitter.
    assert_eq!(
        s.clock.agent_clock(3),
        AgentClock {
            offset_ms: 300.0,
            drift_ppm: -500.0,
            jitter_ms: 5.0
        }
    );
    assert_eq!(load(&s.resolved_toml).expect("round trip"), s);
}

#[test]
fn lockstep_defaults_are_zero_and_scale_one() {
    let s = load(VALID).expect("valid");
    assert_eq!(s.clock.mode, ClockMode::Lockstep);
    assert_eq!(s.clock.time_scale, 1.0);
    assert_eq!(s.clock.agent_clock(2), AgentClock::default());
}

#[test]
fn clock_fields_are_range_checked() {
    let set = |extra: &str| format!("{LOCKSTEP}\n{extra}");
    fails(
        LOCKSTEP,
        &set("time_scale = 0.0"),
        "clock.time_scale",
        "> 0",
    );
    fails(
        LOCKSTEP,
        &set("time_scale = 5000.0"),
        "clock.time_scale",
        "at least 1 ms",
    );
    fails(
        LOCKSTEP,
        &set("offset_ms = -1.0"),
        "clock.offset_ms",
        "0..=",
    );
    fails(
        LOCKSTEP,
        &set("drift_ppm = 2e5"),
        "clock.drift_ppm",
        "<= 100000",
    );
    fails(
        LOCKSTEP,
        &set("jitter_ms = 1000.0"),
        "clock.jitter_ms",
        "below",
    );
    fails(
        LOCKSTEP,
        &set("skew_ms = 1.0"),
        "clock.skew_ms",
        "unknown field",
    );
}

#[test]
fn vessel_clock_errors_name_the_vessel() {
    fails(
        "id = 3\n",
        "id = 3\nclock = { jitter_ms = -2.0 }\n",
        "vessel[1].clock.jitter_ms",
        "vessel 3: is -2",
    );
    fails(
        "id = 3\n",
        "id = 3\nclock = { phase_ms = 2.0 }\n",
        "vessel[1].clock.phase_ms",
        "unknown field",
    );
}

#[test]
fn command_line_overrides_the_clock_and_records_it() {
    let overrides = Overrides {
        seed: None,
        clock_mode: Some(ClockMode::Realtime),
        time_scale: Some(4.0),
        ..Overrides::default()
    };
    let s = load_str_with(
        VALID,
        Path::new("t.toml"),
        &overrides,
        &crate::test_registry::REGISTRY,
    )
    .expect("valid");
    assert_eq!(
        (s.clock.mode, s.clock.time_scale),
        (ClockMode::Realtime, 4.0)
    );
    let stored = load(&s.resolved_toml).expect("round trip");
    assert_eq!(stored.clock.mode, ClockMode::Realtime);
    // Back to lockstep from a real-time file, and a bad scale is refused.
    let back = Overrides {
        clock_mode: Some(ClockMode::Lockstep),
        ..Overrides::default()
    };
    let s = load_str_with(
        &s.resolved_toml,
        Path::new("t.toml"),
        &back,
        &crate::test_registry::REGISTRY,
    )
    .expect("valid");
    assert_eq!(
        (s.clock.mode, s.clock.time_scale),
        (ClockMode::Lockstep, 4.0)
    );
    let bad = Overrides {
        time_scale: Some(-1.0),
        ..Overrides::default()
    };
    let err = load_str_with(
        VALID,
        Path::new("t.toml"),
        &bad,
        &crate::test_registry::REGISTRY,
    )
    .expect_err("refused");
    assert_eq!(err.field, "clock.time_scale");
}

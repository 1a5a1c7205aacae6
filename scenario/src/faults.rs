//! The scenario's `[[fault]]` list: faults injected on purpose at a tick or a time.
//!
//! ```toml
//! [[fault]]
//! kind = "kill"       # kill | stall | restart | delay | drop
//! agent = 3
//! at_tick = 20        # or at_s = 2.0 (rounded up to a tick)
//!
//! [[fault]]
//! kind = "drop"
//! agent = 2
//! at_s = 1.0
//! for_s = 0.5         # stall, delay, drop: how long, in simulated seconds
//! fraction = 0.5      # drop: share of outgoing messages lost
//! # extra_delay_ticks = 4   (delay: added to every link out of the agent)
//! ```

use serde::Deserialize;

use crate::error::FieldError;
use crate::types::Vessel;

/// Most faults one scenario may script.
pub const MAX_FAULTS: usize = 10_000;
/// Largest extra delay a `delay` fault may add, in ticks.
pub const MAX_EXTRA_DELAY_TICKS: u32 = 10_000;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFault {
    pub kind: RawFaultKind,
    pub agent: u16,
    pub at_tick: Option<u64>,
    pub at_s: Option<f64>,
    pub for_s: Option<f64>,
    pub extra_delay_ticks: Option<u32>,
    pub fraction: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RawFaultKind {
    Kill,
    Stall,
    Restart,
    Delay,
    Drop,
}

/// One validated fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Position in the file's list.
    pub index: u32,
    /// The tick before which it is applied, in `1..duration_ticks`.
    pub tick: u64,
    pub agent: u16,
    pub kind: FaultSpec,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultSpec {
    Kill,
    /// `for_s > 0`.
    Stall {
        for_s: f64,
    },
    Restart,
    /// `extra_ticks` in `1..=MAX_EXTRA_DELAY_TICKS`, `for_ticks >= 1`.
    Delay {
        extra_ticks: u32,
        for_ticks: u64,
    },
    /// `fraction` in `[0, 1]`, `for_ticks >= 1`.
    Drop {
        fraction: f64,
        for_ticks: u64,
    },
}

/// Validates the list against the fleet and the run's length; sorted by `(tick, index)`.
pub(crate) fn build(
    raw: Vec<RawFault>,
    vessels: &[Vessel],
    (sampling_period_s, duration_ticks): (f64, u64),
) -> Result<Vec<Fault>, FieldError> {
    if raw.len() > MAX_FAULTS {
        return Err(FieldError::new(
            "fault",
            format!("{} faults, at most {MAX_FAULTS}", raw.len()),
        ));
    }
    let mut faults = Vec::with_capacity(raw.len());
    for (index, fault) in raw.into_iter().enumerate() {
        let field = |name: &str| format!("fault[{index}].{name}");
        if !vessels.iter().any(|v| v.id == fault.agent) {
            return Err(FieldError::new(
                field("agent"),
                format!("{} is not a vessel of the fleet", fault.agent),
            ));
        }
        let tick = fault_tick(&fault, sampling_period_s, &field)?;
        if tick == 0 || tick >= duration_ticks {
            return Err(FieldError::new(
                field(if fault.at_tick.is_some() { "at_tick" } else { "at_s" }),
                format!("is tick {tick}, must be in 1..{duration_ticks} (the run's ticks after the first)"),
            ));
        }
        let kind = spec(&fault, sampling_period_s, &field)?;
        faults.push(Fault {
            index: index as u32,
            tick,
            agent: fault.agent,
            kind,
        });
    }
    faults.sort_by_key(|f| (f.tick, f.index));
    check_sequence(&faults)?;
    Ok(faults)
}

fn fault_tick(
    fault: &RawFault,
    sampling_period_s: f64,
    field: &dyn Fn(&str) -> String,
) -> Result<u64, FieldError> {
    match (fault.at_tick, fault.at_s) {
        (Some(tick), None) => Ok(tick),
        (None, Some(at_s)) if at_s.is_finite() && at_s >= 0.0 => {
            // A time between two ticks takes effect at the next one.
            Ok(ticks_covering(at_s, sampling_period_s))
        }
        (None, Some(at_s)) => Err(FieldError::new(
            field("at_s"),
            format!("is {at_s}, must be >= 0"),
        )),
        _ => Err(FieldError::new(
            field("at_tick"),
            "give exactly one of at_tick and at_s",
        )),
    }
}

/// Ticks needed to cover `seconds`, with a tolerance for times written as multiples of T.
fn ticks_covering(seconds: f64, sampling_period_s: f64) -> u64 {
    (seconds / sampling_period_s - 1e-9).ceil().max(0.0) as u64
}

fn spec(
    fault: &RawFault,
    sampling_period_s: f64,
    field: &dyn Fn(&str) -> String,
) -> Result<FaultSpec, FieldError> {
    let forbid = |name: &str, present: bool| {
        if present {
            Err(FieldError::new(
                field(name),
                format!("does not apply to a {:?} fault", fault.kind).to_lowercase(),
            ))
        } else {
            Ok(())
        }
    };
    let duration = || match fault.for_s {
        Some(for_s) if for_s.is_finite() && for_s > 0.0 => Ok(for_s),
        Some(for_s) => Err(FieldError::new(
            field("for_s"),
            format!("is {for_s}, must be > 0"),
        )),
        None => Err(FieldError::new(field("for_s"), "is required for this kind")),
    };
    let kind = fault.kind;
    forbid(
        "for_s",
        fault.for_s.is_some() && matches!(kind, RawFaultKind::Kill | RawFaultKind::Restart),
    )?;
    forbid(
        "extra_delay_ticks",
        fault.extra_delay_ticks.is_some() && kind != RawFaultKind::Delay,
    )?;
    forbid(
        "fraction",
        fault.fraction.is_some() && kind != RawFaultKind::Drop,
    )?;
    Ok(match kind {
        RawFaultKind::Kill => FaultSpec::Kill,
        RawFaultKind::Restart => FaultSpec::Restart,
        RawFaultKind::Stall => FaultSpec::Stall { for_s: duration()? },
        RawFaultKind::Delay => {
            let extra_ticks = match fault.extra_delay_ticks {
                Some(t) if (1..=MAX_EXTRA_DELAY_TICKS).contains(&t) => t,
                Some(t) => {
                    return Err(FieldError::new(
                        field("extra_delay_ticks"),
                        format!("is {t}, must be in 1..={MAX_EXTRA_DELAY_TICKS}"),
                    ))
                }
                None => {
                    return Err(FieldError::new(
                        field("extra_delay_ticks"),
                        "is required for a delay fault",
                    ))
                }
            };
            FaultSpec::Delay {
                extra_ticks,
                for_ticks: ticks_covering(duration()?, sampling_period_s).max(1),
            }
        }
        RawFaultKind::Drop => {
            let fraction = match fault.fraction {
                Some(f) if (0.0..=1.0).contains(&f) => f,
                Some(f) => {
                    return Err(FieldError::new(
                        field("fraction"),
                        format!("is {f}, must be in [0, 1]"),
                    ))
                }
                None => {
                    return Err(FieldError::new(
                        field("fraction"),
                        "is required for a drop fault",
                    ))
                }
            };
            FaultSpec::Drop {
                fraction,
                for_ticks: ticks_covering(duration()?, sampling_period_s).max(1),
            }
        }
    })
}

/// A kill or a stall needs a running agent, a restart a killed one.
fn check_sequence(faults: &[Fault]) -> Result<(), FieldError> {
    let mut killed = std::collections::BTreeSet::new();
    for fault in faults {
        let field = format!("fault[{}].kind", fault.index);
        let down = killed.contains(&fault.agent);
        match fault.kind {
            FaultSpec::Restart if !down => {
                return Err(FieldError::new(
                    field,
                    format!(
                        "restart of agent {} at tick {}, which is not killed then",
                        fault.agent, fault.tick
                    ),
                ))
            }
            FaultSpec::Restart => {
                killed.remove(&fault.agent);
            }
            _ if down => {
                return Err(FieldError::new(
                    field,
                    format!(
                        "agent {} is killed at tick {} (restart it first)",
                        fault.agent, fault.tick
                    ),
                ))
            }
            FaultSpec::Kill => {
                killed.insert(fault.agent);
            }
            _ => {}
        }
    }
    Ok(())
}

//! The plant's log: what happened to every vessel at every tick.

use serde::{Deserialize, Serialize};

use crate::clock::TickTiming;
use crate::codec::{check_finite, Validate, ValidationError};
use crate::ids::VesselId;

/// Where the input the plant applied at a tick came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum InputSource {
    /// The first input of a sequence the agent sent for this tick.
    Fresh,
    /// The next input of the agent's last sequence (the agent sent none for this tick).
    Held,
    /// Zero: the agent has sent nothing usable.
    Zero,
}

impl InputSource {
    /// Its name in the results: `fresh`, `held`, `zero`.
    pub fn as_str(self) -> &'static str {
        match self {
            InputSource::Fresh => "fresh",
            InputSource::Held => "held",
            InputSource::Zero => "zero",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VesselRow {
    pub vessel: VesselId,
    /// State at the start of the tick.
    pub state: Vec<f64>,
    /// Input applied over the tick.
    pub input: Vec<f64>,
    /// Disturbance that entered over the tick.
    pub disturbance: Vec<f64>,
    pub input_source: InputSource,
    /// Robust MPC's ancillary law: what the plant saw of it over the tick's sub-steps.
    pub substeps: Option<SubstepSummary>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    pub tick: u64,
    pub time_s: f64,
    pub rows: Vec<VesselRow>,
    /// Agents that had not answered when the tick's deadline passed.
    pub late: Vec<VesselId>,
}

/// Something the plant noticed about an agent, or a scripted fault it paused for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlantEvent {
    /// The agent missed a deadline or was reported dead: the plant no longer waits for it and
    /// applies its fallback input (the rest of its last sequence, then zero).
    AgentDown { agent: VesselId },
    /// The agent is heard again (ready after a restart, or answering after a stall): the plant
    /// waits for it again from `tick` on.
    AgentUp { agent: VesselId },
    /// The scripted fault `index` is due before `tick`: the plant waits until it is applied.
    FaultDue { index: u32 },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PlantToCoordinator {
    Record(TickRecord),
    /// At `tick` (before its states go out).
    Event {
        tick: u64,
        event: PlantEvent,
    },
    /// The plant has stopped after `ticks` ticks; `completed` when it reached the scenario's end.
    Finished {
        ticks: u64,
        completed: bool,
        reason: String,
        /// The plant process's CPU time until then.
        cpu: crate::clock::CpuTime,
    },
    /// Real time only, after each tick's record: when the tick was published and when the
    /// answers arrived (docs/REALTIME.md).
    Timing(TickTiming),
}

impl Validate for PlantToCoordinator {
    fn validate(&self) -> Result<(), ValidationError> {
        let PlantToCoordinator::Record(record) = self else {
            return Ok(());
        };
        for row in &record.rows {
            check_finite("rows.state", &row.state)?;
            check_finite("rows.input", &row.input)?;
            check_finite("rows.disturbance", &row.disturbance)?;
            if let Some(summary) = &row.substeps {
                summary.check()?;
            }
        }
        Ok(())
    }
}

/// What the plant saw of an ancillary plan over one tick, at every RK4 stage evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubstepSummary {
    /// `q_bar(t_k)` and `q_bar(t_k + T)` of the plan.
    pub nominal_start: Vec<f64>,
    pub nominal_end: Vec<f64>,
    /// Largest `|u|` applied (every component, every stage evaluation).
    pub max_abs_input: f64,
    /// Largest `|u - u_bar|` (the ancillary part).
    pub max_abs_feedback: f64,
    /// The applied input averaged over the tick (RK4's quadrature weights), per component.
    pub mean_input: Vec<f64>,
    /// Largest `|q - q_bar|` per state component, at the sub-step grid points.
    pub max_abs_deviation: Vec<f64>,
}

impl SubstepSummary {
    pub(crate) fn check(&self) -> Result<(), ValidationError> {
        for v in [
            &self.nominal_start,
            &self.nominal_end,
            &self.max_abs_deviation,
            &self.mean_input,
        ] {
            check_finite("rows.substeps", v)?;
        }
        check_finite("rows.substeps", [self.max_abs_input, self.max_abs_feedback])
    }
}

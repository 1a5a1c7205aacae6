//! What a finished run gives a kind to compute its metrics, files and figures from.

use msgs::agent_to_coordinator::{StepDiagnostics, StepReport};
use serde::{Deserialize, Serialize};

use crate::fleet::Fleet;

/// One row of the plant log: the state at tick `tick`, the input applied over
/// `[tick, tick+1)`, and the disturbance that entered over that interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRecord {
    /// Discrete time index of the sample.
    pub tick: u64,
    /// Wall-clock-free simulation time of the sample in seconds.
    pub time_s: f64,
    /// Vessel identifier.
    pub vessel: u16,
    /// Plant state x_i(tick).
    pub state: Vec<f64>,
    /// Input u_i applied over `[tick, tick+1)`.
    pub input: Vec<f64>,
    /// Disturbance w_i that entered over `[tick, tick+1)`.
    pub disturbance: Vec<f64>,
}

/// A finished run, sorted: trajectories by `(tick, vessel)`, steps by `(tick, agent)`.
#[derive(Debug, Clone, Copy)]
pub struct RunView<'a> {
    /// The scenario's name (figure titles).
    pub name: &'a str,
    pub fleet: &'a Fleet,
    pub trajectories: &'a [TrajectoryRecord],
    pub steps: &'a [StepReport],
    /// What controllers said of their steps beyond the report, by `(tick, agent)`.
    pub diagnostics: &'a [StepDiagnostics],
    /// Ticks the plant ran (`T_sim = ticks T`).
    pub ticks: u64,
    /// Trajectories the agents broadcast, all of them together.
    pub trajectories_sent: u64,
}

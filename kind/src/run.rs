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
    /// What an ancillary law applied over `[tick, tick+1)`, when the plant evaluated one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub substeps: Option<msgs::plant_to_coordinator::SubstepSummary>,
}

/// A finished run, sorted: trajectories by `(tick, vessel)`, steps by `(tick, agent)`.
#[derive(Debug, Clone, Copy)]
pub struct RunView<'a> {
    /// The scenario's name (figure titles).
    pub name: &'a str,
    pub fleet: &'a Fleet,
    pub trajectories: &'a [TrajectoryRecord],
    pub steps: &'a [StepReport],
    /// What controllers said of their steps beyond the report (`Controller::diagnostics`, the
    /// kind's own bytes), by `(tick, agent)`.
    pub diagnostics: &'a [StepDiagnostics],
    /// Ticks the plant ran (`T_sim = ticks T`).
    pub ticks: u64,
    /// Trajectories the agents broadcast, all of them together.
    pub trajectories_sent: u64,
    /// Why the plant ended the run, when it ended it before the last tick (`"diverged: ..."`).
    pub plant_stopped: Option<&'a str>,
}

/// Summary of per-solve latencies in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SolveTimeStats {
    /// Nearest-rank 50th percentile.
    pub median: u64,
    /// Nearest-rank 99th percentile.
    pub p99: u64,
    /// Largest sample.
    pub max: u64,
}

/// Median, p99 and max of solve times, using nearest-rank percentiles so that
/// every reported value is a latency that was actually observed. Empty input
/// gives all zeros.
pub fn solve_time_stats(samples_us: &[u64]) -> SolveTimeStats {
    let mut sorted = samples_us.to_vec();
    sorted.sort_unstable();
    SolveTimeStats {
        median: nearest_rank(&sorted, 50),
        p99: nearest_rank(&sorted, 99),
        max: sorted.last().copied().unwrap_or(0),
    }
}

/// Nearest-rank percentile of sorted data: the value at 1-based rank
/// `ceil(p/100 * n)`, clamped to at least 1; 0 for empty data.
fn nearest_rank(sorted: &[u64], percent: usize) -> u64 {
    let n = sorted.len();
    let rank = (percent * n).div_ceil(100).max(1);
    sorted.get(rank - 1).copied().unwrap_or(0)
}

//! What only the DLMPC agent knows about its step, sent as the kind's own bytes after the step
//! report (`kind::Controller::diagnostics`) and read back by the metrics.

use serde::{Deserialize, Serialize};

/// The value of the agent's Lyapunov function `V_i,2 = 1/2 eta~' K_p eta~ + 1/2 s' M* s` (the
/// ESO part `V_i,3` needs the true current, which the agent cannot know), its estimate of the
/// current, and whether it could still produce a finite input from what it measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DlmpcDiagnostics {
    pub lyapunov: f64,
    /// `w_hat(t_k)`, earth frame (zeros without the ESO).
    pub disturbance_estimate: Vec<f64>,
    /// The ESO's `eta_hat(t_k) = (x, y, psi)` (empty when the agent diverged): the book
    /// companion's Table 5.1 scores the auxiliary law on these.
    #[serde(default)]
    pub position_estimate: Vec<f64>,
    /// `V_dot` of (5.25e) under the applied input and under the auxiliary law.
    pub lyapunov_rate_applied: f64,
    pub lyapunov_rate_auxiliary: f64,
    /// SCP iterations used (0 for the auxiliary law alone).
    pub iterations: u32,
    /// The measurement or the controller's numbers were no longer finite: the agent applied a
    /// zero input and the run is diverged.
    pub diverged: bool,
}

/// One agent's diagnostics at one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Reported {
    pub agent: u16,
    pub tick: u64,
    pub values: DlmpcDiagnostics,
}

/// The run's diagnostics that decode and are finite, by `(tick, agent)`; the others are dropped
/// and counted in the second value.
pub fn decode_all(
    reports: &[msgs::agent_to_coordinator::StepDiagnostics],
) -> (Vec<Reported>, usize) {
    let mut dropped = 0;
    let mut out: Vec<Reported> = reports
        .iter()
        .filter_map(|report| {
            let values: Option<DlmpcDiagnostics> = kind::decode_params(&report.payload)
                .ok()
                .filter(|v: &DlmpcDiagnostics| {
                    [
                        v.lyapunov,
                        v.lyapunov_rate_applied,
                        v.lyapunov_rate_auxiliary,
                    ]
                    .iter()
                    .chain(&v.disturbance_estimate)
                    .chain(&v.position_estimate)
                    .all(|x| x.is_finite())
                });
            if values.is_none() {
                dropped += 1;
            }
            Some(Reported {
                agent: report.agent.get(),
                tick: report.tick,
                values: values?,
            })
        })
        .collect();
    out.sort_by_key(|r| (r.tick, r.agent));
    (out, dropped)
}

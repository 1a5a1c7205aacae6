//! Baseline protocols of thesis Section 4.6, fed with the raw delayed neighbour states.
//!
//! - [`Predesigned`]: the protocol of \[68\], `u = K sum_j a_ij (x_i(t) - x_j^delayed)`, no
//!   constraint handling;
//! - [`Bounded`]: the saturated protocol of \[169\] (Example 1),
//!   `u = sat_{u_max}(K' sum_j a_ij (x_i(t) - x_j^delayed))` componentwise.
//!
//! `x_j^delayed` is `states[0]` of the neighbour's latest delivered broadcast as is: no shift, no
//! prediction. Both broadcast only their current state.

use std::time::Instant;

use nalgebra::{DMatrix, DVector};

use super::linalg;
use super::{BaselineParams, Controller, ControllerError, SolveStatus, StepContext, StepOutcome};

/// `u = K sum_j a_ij (x_i - x_j^delayed)`, optionally saturated.
#[derive(Debug, Clone)]
struct DelayedConsensusLaw {
    gain_k: DMatrix<f64>,
    n: usize,
    saturation: Option<f64>,
}

impl DelayedConsensusLaw {
    fn new(params: &BaselineParams, saturation: Option<f64>) -> Result<Self, ControllerError> {
        let dims = linalg::validate_system(&params.a, &params.b, &params.gain_k)?;
        if let Some(bound) = saturation {
            linalg::check_positive("u_max", bound)?;
        }
        Ok(Self {
            gain_k: params.gain_k.clone(),
            n: dims.n,
            saturation,
        })
    }

    fn step(&self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let started = Instant::now();
        linalg::check_vector("measured state", ctx.state, self.n)?;
        let weight_sum = linalg::validate_neighbours(ctx.neighbours, self.n)?;
        // w x_i - sum_j a_ij x_j  =  sum_j a_ij (x_i - x_j)
        let mut disagreement = ctx.state * weight_sum;
        for info in ctx.neighbours {
            disagreement.axpy(-info.weight, &info.states[0], 1.0);
        }
        let mut input = &self.gain_k * disagreement;
        if let Some(bound) = self.saturation {
            linalg::saturate(&mut input, bound);
        }
        linalg::check_finite("baseline input", input.as_slice())?;
        Ok(StepOutcome {
            inputs: vec![input],
            broadcast: vec![ctx.state.clone()],
            status: SolveStatus::NotSolved,
            cost: 0.0,
            fallback: None,
            solve_time_us: u64::try_from(started.elapsed().as_micros()).unwrap_or(u64::MAX),
            ancillary: None,
            hold_ticks: 1,
            consistency_active: false,
            budget_missed: false,
        })
    }
}

/// The unconstrained protocol of \[68\] on raw delayed neighbour states.
#[derive(Debug, Clone)]
pub struct Predesigned {
    law: DelayedConsensusLaw,
}

impl Predesigned {
    pub fn new(params: &BaselineParams) -> Result<Self, ControllerError> {
        Ok(Self {
            law: DelayedConsensusLaw::new(params, None)?,
        })
    }
}

impl Controller for Predesigned {
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        vec![initial_state.clone()]
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        self.law.step(ctx)
    }

    fn name(&self) -> &'static str {
        "predesigned"
    }
}

/// The saturated protocol of \[169\] on raw delayed neighbour states.
#[derive(Debug, Clone)]
pub struct Bounded {
    law: DelayedConsensusLaw,
}

impl Bounded {
    pub fn new(params: &BaselineParams) -> Result<Self, ControllerError> {
        Ok(Self {
            law: DelayedConsensusLaw::new(params, Some(params.u_max))?,
        })
    }
}

impl Controller for Bounded {
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        vec![initial_state.clone()]
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        self.law.step(ctx)
    }

    fn name(&self) -> &'static str {
        "bounded"
    }
}

#[cfg(test)]
mod tests {
    use super::super::NeighbourInfo;
    use super::*;

    fn params() -> BaselineParams {
        BaselineParams {
            a: DMatrix::identity(2, 2),
            b: DMatrix::from_column_slice(2, 1, &[1.0, 0.0]),
            gain_k: DMatrix::from_row_slice(1, 2, &[-1.0, -2.0]),
            u_max: 0.5,
        }
    }

    #[test]
    fn uses_the_first_delivered_state_and_saturates_only_when_bounded() {
        let state = DVector::from_vec(vec![1.0, 1.0]);
        // states[1] must be ignored: raw delayed information, no shift.
        let first = vec![
            DVector::from_vec(vec![0.0, 0.0]),
            DVector::from_vec(vec![9.0, 9.0]),
        ];
        let second = vec![DVector::from_vec(vec![2.0, 0.0])];
        let neighbours = [
            NeighbourInfo {
                id: 1,
                weight: 0.5,
                sent_tick: 0,
                states: &first,
            },
            NeighbourInfo {
                id: 2,
                weight: 0.5,
                sent_tick: 2,
                states: &second,
            },
        ];
        let ctx = StepContext {
            tick: 3,
            state: &state,
            neighbours: &neighbours,
            deadline: None,
        };
        // sum a_ij (x_i - x_j) = 0.5 [1, 1] + 0.5 [-1, 1] = [0, 1]; K [0, 1] = -2.
        let raw = Predesigned::new(&params()).unwrap().step(&ctx).unwrap();
        assert_eq!(raw.inputs, vec![DVector::from_element(1, -2.0)]);
        assert_eq!(raw.broadcast, vec![state.clone()]);
        assert_eq!(raw.status, SolveStatus::NotSolved);
        let bounded = Bounded::new(&params()).unwrap().step(&ctx).unwrap();
        assert_eq!(bounded.inputs, vec![DVector::from_element(1, -0.5)]);
    }
}

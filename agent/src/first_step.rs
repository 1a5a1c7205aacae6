//! An agent's first step, solved before the run starts.
//!
//! At a fresh start every input of the first step is known before the plant's tick 0: the
//! agent's own initial state (what the plant measures at tick 0) and its neighbours' assumed
//! broadcasts (Assumption 4.3, seeded from their initial states). Solving that step during
//! set-up, before `Ready`, takes the run's most expensive tick out of the clock: its steps run
//! with cold caches and their first allocations, and at scale most of the fleet's problems are
//! infeasible then (the 1000-agent fleet of `fleet bench`: 148 ms for tick 0 in-process, about 60 for
//! ticks 1 and 2), so in real time tick 0's answers came late whatever the grouping
//! (BENCHMARKS.md, "Real-time fleets"). A real deployment does the same: the first plan is
//! ready when the mission starts.
//!
//! The answer is used only when tick 0's inputs are, bit for bit, the ones it was solved for;
//! otherwise the controller (which has taken that step) is built anew and steps as usual. So a
//! run's results never depend on it.

use nalgebra::DVector;

use kind::StepOutcome;

use crate::step_core::Views;

/// The first step's outcome and the inputs it was computed from.
pub(crate) struct FirstStep {
    state: Vec<u64>,
    neighbours: Vec<Input>,
    outcome: StepOutcome,
}

/// One neighbour's part of a step's inputs, as bits.
#[derive(Debug, PartialEq, Eq)]
struct Input {
    id: u16,
    weight: u64,
    sent_tick: u64,
    states: Vec<u64>,
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn inputs(views: &Views<'_>) -> Vec<Input> {
    views
        .neighbours
        .iter()
        .map(|n| Input {
            id: n.id,
            weight: n.weight.to_bits(),
            sent_tick: n.sent_tick,
            states: n.states.iter().flat_map(|s| bits(s.as_slice())).collect(),
        })
        .collect()
}

impl FirstStep {
    /// Keeps `outcome`, the step at tick 0 from `state` with the neighbours `views`.
    pub(crate) fn new(state: &DVector<f64>, views: &Views<'_>, outcome: StepOutcome) -> Self {
        Self {
            state: bits(state.as_slice()),
            neighbours: inputs(views),
            outcome,
        }
    }

    /// The kept outcome if the step at `tick` from `state` with `views` is the one it was
    /// computed for; `None` otherwise.
    pub(crate) fn answer(
        self,
        tick: u64,
        state: &DVector<f64>,
        views: &Views<'_>,
    ) -> Option<StepOutcome> {
        let same =
            tick == 0 && self.state == bits(state.as_slice()) && self.neighbours == inputs(views);
        same.then_some(self.outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inbox::Delivered;
    use crate::step_core::{neighbour_views, Heard};
    use kind::controller::SolveStatus;

    fn outcome() -> StepOutcome {
        StepOutcome {
            inputs: vec![DVector::from_element(1, 0.5)],
            broadcast: vec![DVector::zeros(2)],
            status: SolveStatus::Solved,
            cost: 1.0,
            fallback: None,
            solve_time_us: 7,
            ancillary: None,
            hold_ticks: 1,
            consistency_active: false,
            budget_missed: false,
        }
    }

    fn heard(delivered: &Delivered) -> [Heard<'_>; 1] {
        [Heard {
            id: 2,
            weight: 0.5,
            latest: Some(delivered),
        }]
    }

    #[test]
    fn the_first_step_answers_only_the_inputs_it_was_solved_for() {
        let state = DVector::from_vec(vec![1.0, 0.0]);
        let seeded = Delivered {
            sent_tick: 0,
            states: vec![DVector::from_vec(vec![0.25, 0.0])],
        };
        let seeded_views = neighbour_views(heard(&seeded).into_iter(), 0, None);
        let first = || FirstStep::new(&state, &seeded_views, outcome());
        assert_eq!(first().answer(0, &state, &seeded_views), Some(outcome()));
        // Another tick, a state that differs in one bit (-0 is not 0), another neighbour plan.
        assert_eq!(first().answer(1, &state, &seeded_views), None);
        let signed = DVector::from_vec(vec![1.0, -0.0]);
        assert_eq!(first().answer(0, &signed, &seeded_views), None);
        let moved = Delivered {
            sent_tick: 0,
            states: vec![DVector::from_vec(vec![0.25, 1e-300])],
        };
        let moved_views = neighbour_views(heard(&moved).into_iter(), 0, None);
        assert_eq!(first().answer(0, &state, &moved_views), None);
        // A neighbour not heard at all.
        let none = neighbour_views(std::iter::empty(), 0, None);
        assert_eq!(first().answer(0, &state, &none), None);
    }
}

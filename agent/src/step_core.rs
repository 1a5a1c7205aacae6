//! What a controller sees at a tick, and the step itself: one core that the lockstep agent,
//! the real-time agent and the in-process runner (`inproc`) all call, so that they cannot drift
//! apart.

use std::time::{Duration, Instant};

use nalgebra::DVector;
use smallvec::SmallVec;

use crate::inbox::Delivered;
use kind::{Controller, ControllerError, NeighbourInfo, StepContext, StepOutcome};

/// Neighbours a step sees without allocating their list (more spill to the heap).
const INLINE_NEIGHBOURS: usize = 8;

/// One incoming link as the step core reads it: the neighbour, its weight `a_ij`, and its
/// latest delivered broadcast, if any.
#[derive(Debug, Clone, Copy)]
pub struct Heard<'a> {
    pub id: u16,
    pub weight: f64,
    pub latest: Option<&'a Delivered>,
}

/// A neighbour's broadcast older than this many ticks is left out of the problem (if the
/// controller allows): past its own length it holds nothing but the extension rule, and with a
/// dead or frozen neighbour it never gets fresher. The bound is the broadcast's length.
pub fn age_out_ticks(broadcast_len: usize) -> u64 {
    broadcast_len.max(1) as u64
}

/// The neighbours a controller sees at `tick`, and how many known ones were aged out.
#[derive(Debug)]
pub struct Views<'a> {
    pub neighbours: SmallVec<[NeighbourInfo<'a>; INLINE_NEIGHBOURS]>,
    pub aged_out: usize,
}

/// `heard` yields every incoming link (it is walked up to three times, so it is a cheap clone
/// of an iterator over the agent's links, not a collected list). Every neighbour heard from, except those whose last broadcast is older than `age_out`
/// ticks (`None`: none is dropped); never all of them: with every neighbour dead or frozen,
/// their old plans (extended by the algorithm's rule) are still better than none.
pub fn neighbour_views<'a>(
    heard: impl Iterator<Item = Heard<'a>> + Clone,
    tick: u64,
    age_out: Option<u64>,
) -> Views<'a> {
    let fresh =
        |sent_tick: u64| age_out.is_none_or(|bound| tick.saturating_sub(sent_tick) <= bound);
    let view = |link: Heard<'a>, delivered: &'a Delivered| NeighbourInfo {
        id: link.id,
        weight: link.weight,
        sent_tick: delivered.sent_tick,
        states: &delivered.states,
    };
    let known = heard.clone().filter(|link| link.latest.is_some()).count();
    let neighbours: SmallVec<[NeighbourInfo<'a>; INLINE_NEIGHBOURS]> = heard
        .clone()
        .filter_map(|link| {
            let delivered = link.latest.filter(|d| fresh(d.sent_tick))?;
            Some(view(link, delivered))
        })
        .collect();
    let neighbours = if neighbours.is_empty() && known > 0 {
        heard
            .filter_map(|link| Some(view(link, link.latest?)))
            .collect()
    } else {
        neighbours
    };
    Views {
        aged_out: known - neighbours.len(),
        neighbours,
    }
}

/// The age-out bound `controller` asks for (`None` if it keeps aged neighbours).
pub fn age_out_for(controller: &(impl Controller + ?Sized), age_out_ticks: u64) -> Option<u64> {
    controller.drops_aged_neighbours().then_some(age_out_ticks)
}

/// One controller step at `tick` from `state`, with the neighbours [`neighbour_views`] gives,
/// within `budget` if the agent has one (`AgentSetup::step_budget`).
///
/// The controller gets the step's deadline (`budget` after now) in its context; the outcome is
/// marked as a budget miss ([`StepOutcome::budget_missed`]) when the controller says it returned
/// because of the deadline, or when the step took longer than the budget whatever it says (a
/// controller that cannot stop in time is counted too). Without a budget the step is exactly
/// what it was before budgets existed.
pub fn step(
    controller: &mut (impl Controller + ?Sized),
    tick: u64,
    state: &DVector<f64>,
    views: &Views<'_>,
    budget: Option<Duration>,
) -> Result<StepOutcome, ControllerError> {
    let started = Instant::now();
    let mut outcome = controller.step(&StepContext {
        tick,
        state,
        neighbours: &views.neighbours,
        deadline: budget.map(|b| started + b),
    })?;
    if let Some(budget) = budget {
        let took = started.elapsed();
        outcome.budget_missed |= took > budget;
        if outcome.budget_missed {
            tracing::debug!(tick, ?took, ?budget, status = ?outcome.status, fallback = ?outcome.fallback, "step missed its budget");
        }
    } else {
        // A controller has no deadline to miss without a budget.
        outcome.budget_missed = false;
    }
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delivered(sent_tick: u64) -> Delivered {
        Delivered {
            sent_tick,
            states: vec![DVector::zeros(2)],
        }
    }

    #[test]
    fn stale_neighbours_are_cut_but_never_all_of_them() {
        let (old, new) = (delivered(2), delivered(9));
        let heard = [
            Heard {
                id: 1,
                weight: 0.5,
                latest: Some(&old),
            },
            Heard {
                id: 2,
                weight: 0.5,
                latest: Some(&new),
            },
            Heard {
                id: 3,
                weight: 1.0,
                latest: None,
            },
        ];
        let views = neighbour_views(heard.iter().copied(), 10, Some(3));
        let ids: Vec<u16> = views.neighbours.iter().map(|n| n.id).collect();
        assert_eq!((ids, views.aged_out), (vec![2], 1));
        // Both stale: both kept.
        let views = neighbour_views(heard.iter().copied(), 20, Some(3));
        assert_eq!((views.neighbours.len(), views.aged_out), (2, 0));
        // A controller that keeps aged neighbours sees every one heard from.
        let views = neighbour_views(heard.iter().copied(), 20, None);
        assert_eq!(views.neighbours.len(), 2);
    }

    /// A controller that takes `took` per step, or stops at its deadline if `honours` it.
    struct Sleeper {
        took: Duration,
        honours: bool,
    }

    impl Controller for Sleeper {
        fn initial_broadcast(&self, x: &DVector<f64>) -> Vec<DVector<f64>> {
            vec![x.clone()]
        }

        fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
            let end = Instant::now() + self.took;
            let stop = match ctx.deadline {
                Some(deadline) if self.honours => end.min(deadline),
                _ => end,
            };
            std::thread::sleep(stop.saturating_duration_since(Instant::now()));
            Ok(StepOutcome {
                inputs: vec![DVector::zeros(1)],
                broadcast: vec![ctx.state.clone()],
                status: kind::controller::SolveStatus::Solved,
                cost: 0.0,
                fallback: None,
                solve_time_us: 0,
                ancillary: None,
                hold_ticks: 1,
                consistency_active: false,
                // Says it was cut short whenever it had a deadline: the core must clear that
                // without a budget.
                budget_missed: ctx.deadline.is_some() && self.honours && stop < end,
            })
        }

        fn name(&self) -> &'static str {
            "sleeper"
        }
    }

    fn run(controller: &mut Sleeper, budget: Option<Duration>) -> (bool, Duration) {
        let views = neighbour_views(std::iter::empty(), 0, None);
        let started = Instant::now();
        let outcome = step(controller, 0, &DVector::zeros(1), &views, budget).expect("steps");
        (outcome.budget_missed, started.elapsed())
    }

    #[test]
    fn a_step_over_its_budget_is_a_miss_whether_or_not_the_controller_says_so() {
        let slow = Duration::from_millis(30);
        let budget = Some(Duration::from_millis(5));
        // Ignores the deadline: the core counts the miss from the clock.
        let mut ignores = Sleeper {
            took: slow,
            honours: false,
        };
        let (missed, took) = run(&mut ignores, budget);
        assert!(missed && took >= slow, "{took:?}");
        // Honours it: back in time, and the miss is the controller's word.
        let mut honours = Sleeper {
            took: slow,
            honours: true,
        };
        let (missed, took) = run(&mut honours, budget);
        assert!(missed && took < slow, "{took:?}");
        // Within its budget, or without one: no miss.
        let mut quick = Sleeper {
            took: Duration::ZERO,
            honours: true,
        };
        assert!(!run(&mut quick, Some(Duration::from_secs(10))).0);
        assert!(!run(&mut ignores, None).0);
    }
}

//! In-process closed loop of a whole fleet, without processes: every agent steps once per tick
//! with the latest broadcast delivered on each incoming link, as the multi-process runtime's
//! inbox will provide it.

use std::collections::BTreeMap;

use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::super::{
    build, ConsensusParams, Controller, Fallback, NeighbourInfo, SolveStatus, StepContext,
};
use super::examples::Example;

/// Communication delay model, in ticks (a message sent at `t` is usable from `t + delay`).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Delays {
    Fixed(u64),
    /// Uniform in `[1, max]` per message, from a seeded stream per directed link.
    Random {
        max: u64,
        seed: u64,
    },
}

/// What a closed-loop run produced.
#[derive(Debug, Clone, Default)]
pub(crate) struct RunSummary {
    /// Disagreement `D(t)` for `t = 0..=ticks`.
    pub disagreement: Vec<f64>,
    /// Largest `|u|` component applied.
    pub max_abs_input: f64,
    pub statuses: BTreeMap<SolveStatus, usize>,
    pub fallbacks: BTreeMap<Fallback, usize>,
    pub step_times_us: Vec<u64>,
    /// `(tick, agent, status)` of every step whose status was not `Solved`.
    pub not_solved_steps: Vec<(u64, usize, SolveStatus)>,
}

impl RunSummary {
    /// First tick at which `D(t) < fraction * D(0)`.
    pub fn first_below(&self, fraction: f64) -> Option<usize> {
        let threshold = fraction * self.disagreement[0];
        self.disagreement.iter().position(|d| *d < threshold)
    }

    /// First tick at which `D(t) < threshold`.
    pub fn first_below_absolute(&self, threshold: f64) -> Option<usize> {
        self.disagreement.iter().position(|d| *d < threshold)
    }

    pub fn median_step_us(&self) -> u64 {
        let mut times = self.step_times_us.clone();
        times.sort_unstable();
        times.get(times.len() / 2).copied().unwrap_or(0)
    }

    /// One line for the test log.
    pub fn describe(&self, label: &str) -> String {
        let d = |t: usize| self.disagreement.get(t).copied().unwrap_or(f64::NAN);
        format!(
            "{label}: D(0)={:.4} D(10)={:.3e} D(20)={:.3e} D(40)={:.3e} D(80)={:.3e} \
             D(end)={:.3e} | <1e-2 D0 at {:?}, <1e-3 D0 at {:?}, <1e-3 at {:?} | max|u|={:.4} | \
             statuses={:?} fallbacks={:?} | median step {} us",
            d(0),
            d(10),
            d(20),
            d(40),
            d(80),
            self.disagreement.last().copied().unwrap_or(f64::NAN),
            self.first_below(1e-2),
            self.first_below(1e-3),
            self.first_below_absolute(1e-3),
            self.max_abs_input,
            self.statuses,
            self.fallbacks,
            self.median_step_us(),
        )
    }
}

#[derive(Debug, Clone)]
struct Message {
    deliver_tick: u64,
    sent_tick: u64,
    states: Vec<DVector<f64>>,
}

/// Directed link `from -> to` with its in-flight messages and the receiver's inbox slot.
#[derive(Debug)]
struct Link {
    from: usize,
    delays: Delays,
    rng: ChaCha8Rng,
    in_flight: Vec<Message>,
    inbox: Message,
}

impl Link {
    fn delay(&mut self) -> u64 {
        match self.delays {
            Delays::Fixed(d) => d,
            Delays::Random { max, .. } => self.rng.random_range(1..=max),
        }
    }

    /// Moves due messages into the inbox; an older message arriving late never replaces a newer.
    fn deliver(&mut self, tick: u64) {
        let (due, later): (Vec<_>, Vec<_>) = self
            .in_flight
            .drain(..)
            .partition(|m| m.deliver_tick <= tick);
        self.in_flight = later;
        for message in due {
            if message.sent_tick >= self.inbox.sent_tick {
                self.inbox = message;
            }
        }
    }
}

fn disagreement(example: &Example, states: &[DVector<f64>]) -> f64 {
    let total: f64 = example
        .neighbours
        .iter()
        .enumerate()
        .flat_map(|(i, list)| list.iter().map(move |&j| (i, j)))
        .map(|(i, j)| example.weight * (&states[i] - &states[j]).norm())
        .sum();
    total / example.fleet_size() as f64
}

fn build_links(
    example: &Example,
    controllers: &[Box<dyn Controller>],
    delays: Delays,
) -> Vec<Vec<Link>> {
    let seed = match delays {
        Delays::Random { seed, .. } => seed,
        Delays::Fixed(_) => 0,
    };
    let m = example.fleet_size() as u64;
    example
        .neighbours
        .iter()
        .enumerate()
        .map(|(to, list)| {
            list.iter()
                .map(|&from| Link {
                    from,
                    delays,
                    rng: ChaCha8Rng::seed_from_u64(seed ^ (from as u64 * m + to as u64 + 1)),
                    in_flight: Vec::new(),
                    // Assumption 4.3: tau(0) = 0, the initial broadcast is known at tick 0.
                    inbox: Message {
                        deliver_tick: 0,
                        sent_tick: 0,
                        states: controllers[from].initial_broadcast(&example.initial_states[from]),
                    },
                })
                .collect()
        })
        .collect()
}

/// Runs `ticks` steps of the whole fleet with every agent using `params`.
pub(crate) fn simulate(
    example: &Example,
    params: &ConsensusParams,
    delays: Delays,
    ticks: u64,
) -> RunSummary {
    let controllers = (0..example.fleet_size())
        .map(|_| build(params).expect("valid example parameters"))
        .collect();
    simulate_controllers(example, controllers, delays, ticks)
}

/// [`simulate`] with the given controllers, one per agent.
pub(crate) fn simulate_controllers(
    example: &Example,
    mut controllers: Vec<Box<dyn Controller>>,
    delays: Delays,
    ticks: u64,
) -> RunSummary {
    let mut links = build_links(example, &controllers, delays);
    let mut states = example.initial_states.clone();
    let mut summary = RunSummary::default();
    for tick in 0..ticks {
        summary.disagreement.push(disagreement(example, &states));
        let mut broadcasts = Vec::with_capacity(states.len());
        let mut inputs = Vec::with_capacity(states.len());
        for (agent, controller) in controllers.iter_mut().enumerate() {
            links[agent].iter_mut().for_each(|l| l.deliver(tick));
            let neighbours: Vec<NeighbourInfo<'_>> = links[agent]
                .iter()
                .map(|l| NeighbourInfo {
                    id: l.from as u16,
                    weight: example.weight,
                    sent_tick: l.inbox.sent_tick,
                    states: &l.inbox.states,
                })
                .collect();
            let ctx = StepContext {
                tick,
                state: &states[agent],
                neighbours: &neighbours,
                deadline: None,
            };
            let outcome = controller.step(&ctx).expect("controller step");
            *summary.statuses.entry(outcome.status).or_default() += 1;
            if let Some(fallback) = outcome.fallback {
                *summary.fallbacks.entry(fallback).or_default() += 1;
            }
            if !matches!(outcome.status, SolveStatus::Solved | SolveStatus::NotSolved) {
                summary.not_solved_steps.push((tick, agent, outcome.status));
            }
            summary.step_times_us.push(outcome.solve_time_us);
            summary.max_abs_input = summary.max_abs_input.max(outcome.inputs[0].amax());
            inputs.push(outcome.inputs[0].clone());
            broadcasts.push(outcome.broadcast);
        }
        for (state, input) in states.iter_mut().zip(&inputs) {
            *state = &example.a * &*state + &example.b * input;
        }
        for receiver in links.iter_mut() {
            for link in receiver.iter_mut() {
                let delay = link.delay();
                link.in_flight.push(Message {
                    deliver_tick: tick + delay,
                    sent_tick: tick,
                    states: broadcasts[link.from].clone(),
                });
            }
        }
    }
    summary.disagreement.push(disagreement(example, &states));
    summary
}

//! The in-process runner: a whole fleet in one process, one thread, no IPC.
//!
//! It runs what the processes run, taken from the same libraries: the coordinator's setups
//! ([`coordinator::serve`]), each agent's controller ([`agent::build_controller`]), delay lines and
//! schedule ([`agent::inbox`], [`agent::schedule`]), and the plant's vessels and lockstep step
//! ([`plant::lockstep::apply_and_step`]). Only the transport is gone: a broadcast is pushed
//! straight into its receivers' delay lines and an answer straight into the vessel. The delay
//! of every message is drawn from the same seeded per-link stream as in a fleet run, and the
//! lockstep order is the same (every agent computes tick `k` before the plant steps), so a
//! scenario gives the same trajectories in-process as over the bus.
//!
//! Uses: the runtime's overhead ratio (`fleet bench scale`), parameter sweeps, and benchmarks
//! that need a controller at a representative state of a run.

use std::collections::BTreeMap;
use std::time::Instant;

use agent::inbox::{link_rng, DelayLine, Delivered};
use agent::schedule::Schedule;
use agent::step_core::{self, Heard};
use kind::controller::{Fallback, SolveStatus};
use kind::Registry;
use kind::{Controller, ControllerError, StepContext, StepOutcome};
use msgs::agent_to_agent::Trajectory;
use msgs::coordinator_to_all::{AgentSetup, PlantSetup};
use msgs::plant_to_coordinator::TickRecord;
use msgs::{RunId, VesselId};
use nalgebra::DVector;
use plant::vessel::Vessel;
use scenario::Scenario;

#[derive(Debug, thiserror::Error)]
pub enum InProcessError {
    #[error("building the setups: {0}")]
    Setup(String),
    #[error("agent {agent}: {source}")]
    Controller {
        agent: VesselId,
        #[source]
        source: ControllerError,
    },
    #[error("the scenario scripts {0} faults: killing and restarting processes needs the multi-process runtime (`fleet run`)")]
    Faults(usize),
    #[error("agent {agent} lists neighbour {neighbour}, which is not in the fleet")]
    UnknownNeighbour {
        agent: VesselId,
        neighbour: VesselId,
    },
}

/// One incoming link of an agent.
#[derive(Debug)]
struct Link {
    from: VesselId,
    weight: f64,
    line: DelayLine,
}

/// One agent: its controller, schedule and delay lines, as in the agent process.
struct LocalAgent<C: ?Sized> {
    setup: AgentSetup,
    /// As the agent process's ([`agent::step_core::age_out_ticks`]).
    age_out_ticks: u64,
    controller: Box<C>,
    schedule: Schedule,
    links: Vec<Link>,
}

/// Counts of what a run's controllers returned.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunStats {
    pub ticks: u64,
    pub steps: u64,
    pub statuses: BTreeMap<SolveStatus, u64>,
    pub fallbacks: BTreeMap<Fallback, u64>,
    /// Sum of the controllers' own step times, microseconds.
    pub solve_time_us: u64,
    /// Sum of the steps' wall times on the runner's clock (around each `Controller::step`),
    /// nanoseconds: the controllers' own clocks give whole microseconds, too coarse for steps
    /// of a few.
    pub step_time_ns: u64,
    /// Steps that missed their agent's compute budget (as `agents.csv`'s `budget_missed`).
    pub budget_misses: u64,
}

impl RunStats {
    /// Mean wall time of a controller step, microseconds (0 before any step).
    pub fn mean_step_us(&self) -> f64 {
        if self.steps == 0 {
            return 0.0;
        }
        self.step_time_ns as f64 / self.steps as f64 / 1e3
    }
}

/// Memory written before each agent's turn, to push the last turn's data out of the caches as
/// the other processes of a fleet do between two turns of an agent process. For measuring
/// what cold caches cost a step (BENCHMARKS.md 3.1), not for results.
#[derive(Debug)]
struct CacheCooler {
    memory: Vec<u8>,
    /// Bytes from one write to the next: a cache line (64 on x86-64 and most arm64 cores)
    /// pushes out the caches; a page (4096) mostly the TLB's entries, touching few lines.
    stride: usize,
}

impl CacheCooler {
    fn cool(&mut self) {
        for chunk in self.memory.chunks_mut(self.stride) {
            chunk[0] = chunk[0].wrapping_add(1);
        }
        std::hint::black_box(&self.memory);
    }
}

/// The whole fleet in one process. `C` is the controller type: `dyn Controller` for a
/// scenario's controllers, or a concrete one when a caller needs to reach into it.
pub struct InProcessFleet<C: ?Sized = dyn Controller> {
    plant: PlantSetup,
    vessels: Vec<Vessel>,
    agents: Vec<LocalAgent<C>>,
    /// `receivers[j]`: `(agent index, link index)` of every link fed by agent `j`.
    receivers: Vec<Vec<(usize, usize)>>,
    tick: u64,
    stats: RunStats,
    cooler: Option<CacheCooler>,
}

impl std::fmt::Debug for InProcessFleet<dyn Controller> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InProcessFleet")
            .field("vessels", &self.vessels.len())
            .field("tick", &self.tick)
            .finish_non_exhaustive()
    }
}

impl InProcessFleet<dyn Controller> {
    /// The scenario's fleet with the scenario's controllers (`kinds`: the registry of this
    /// build, for plug-in kinds).
    pub fn from_scenario(scenario: &Scenario, kinds: &Registry) -> Result<Self, InProcessError> {
        Self::with_controllers(scenario, kinds, |setup| {
            agent::build_controller(setup, kinds)
        })
    }
}

impl<C: Controller + ?Sized> InProcessFleet<C> {
    /// The scenario's fleet with controllers made by `build` from each agent's setup.
    pub fn with_controllers(
        scenario: &Scenario,
        kinds: &Registry,
        mut build: impl FnMut(&AgentSetup) -> Result<Box<C>, ControllerError>,
    ) -> Result<Self, InProcessError> {
        if !scenario.faults.is_empty() {
            return Err(InProcessError::Faults(scenario.faults.len()));
        }
        let run = RunId::new("in-process".to_string())
            .map_err(|e| InProcessError::Setup(e.to_string()))?;
        let setup_error = |e: coordinator::serve::SetupError| InProcessError::Setup(e.to_string());
        let plant = coordinator::serve::plant_setup(scenario, &run).map_err(setup_error)?;
        let agent_setups = coordinator::serve::agent_setups(scenario, &run).map_err(setup_error)?;
        let vessels = plant::lockstep::build_fleet(&plant, kinds)
            .map_err(|e| InProcessError::Setup(e.to_string()))?;
        let ids: Vec<VesselId> = agent_setups.iter().map(|s| s.id).collect();
        let mut agents = Vec::with_capacity(agent_setups.len());
        let mut receivers = vec![Vec::new(); agent_setups.len()];
        for (index, setup) in agent_setups.into_iter().enumerate() {
            let controller = build(&setup).map_err(|source| InProcessError::Controller {
                agent: setup.id,
                source,
            })?;
            let mut links = Vec::with_capacity(setup.neighbours.len());
            for (slot, spec) in setup.neighbours.iter().enumerate() {
                let from = ids.iter().position(|id| *id == spec.id).ok_or(
                    InProcessError::UnknownNeighbour {
                        agent: setup.id,
                        neighbour: spec.id,
                    },
                )?;
                receivers[from].push((index, slot));
                let mut line = DelayLine::new(spec.delay, link_rng(setup.seed, spec.id, setup.id));
                // Assumption 4.3, as the agent process does: the initial broadcast is known.
                line.seed(Delivered {
                    sent_tick: 0,
                    states: controller
                        .initial_broadcast(&DVector::from_column_slice(&spec.initial_state)),
                });
                links.push(Link {
                    from: spec.id,
                    weight: spec.weight,
                    line,
                });
            }
            let plan_len = controller
                .initial_broadcast(&DVector::from_column_slice(&setup.initial_state))
                .len();
            agents.push(LocalAgent {
                setup,
                age_out_ticks: step_core::age_out_ticks(plan_len),
                controller,
                schedule: Schedule::new(),
                links,
            });
        }
        Ok(Self {
            plant,
            vessels,
            agents,
            receivers,
            tick: 0,
            stats: RunStats::default(),
            cooler: None,
        })
    }

    /// Number of vessels.
    pub fn len(&self) -> usize {
        self.vessels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vessels.is_empty()
    }

    /// The next tick to run.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The scenario's length in ticks.
    pub fn duration_ticks(&self) -> u64 {
        self.plant.duration_ticks
    }

    pub fn stats(&self) -> &RunStats {
        &self.stats
    }

    /// True states of the vessels, in the scenario's order.
    pub fn states(&self) -> impl Iterator<Item = (VesselId, &DVector<f64>)> {
        self.vessels.iter().map(|v| (v.id, &v.state))
    }

    /// Agent `index`'s controller.
    pub fn controller_mut(&mut self, index: usize) -> &mut C {
        &mut self.agents[index].controller
    }

    /// Writes one byte every `stride` bytes (at least 1) of `bytes` of memory before each
    /// agent's turn from now on (none: `bytes` 0), so that each turn starts with caches (a
    /// stride of a cache line, 64) or TLB entries (a page, 4096) about as cold as an agent
    /// process finds them. The trajectories stay the same; only the timing changes.
    pub fn cool_caches_between_agents(&mut self, bytes: usize, stride: usize) {
        self.cooler = (bytes > 0).then(|| CacheCooler {
            memory: vec![0; bytes],
            stride: stride.max(1),
        });
    }

    /// Runs the rest of the scenario; returns every tick's record.
    pub fn run(&mut self) -> Result<Vec<TickRecord>, InProcessError> {
        let remaining = self.plant.duration_ticks.saturating_sub(self.tick);
        (0..remaining).map(|_| self.step()).collect()
    }

    /// One lockstep tick: every agent that is due computes, broadcasts and answers; then the
    /// plant applies the inputs and steps the vessels.
    pub fn step(&mut self) -> Result<TickRecord, InProcessError> {
        let tick = self.tick;
        let mut answered = std::collections::BTreeSet::new();
        for index in 0..self.agents.len() {
            if let Some(cooler) = &mut self.cooler {
                cooler.cool();
            }
            self.deliver(index, tick);
            if !self.agents[index].schedule.is_due(tick) {
                answered.insert(self.agents[index].setup.id);
                continue;
            }
            let state = self.vessels[index].state.clone();
            let (broadcast, mut outcome) = self.compute(index, tick, &state)?;
            for &(receiver, slot) in &self.receivers[index] {
                self.agents[receiver].links[slot].line.push(&broadcast);
            }
            let inputs: Vec<Vec<f64>> = outcome
                .inputs
                .iter()
                .map(|u| u.as_slice().to_vec())
                .collect();
            // The plant's own acceptance: the sequence with its ancillary plan (Chapter 6).
            plant::lockstep::accept(&mut self.vessels[index], &inputs, outcome.ancillary.take());
            // As the agent process does: the next step refills this one's vectors.
            self.agents[index].controller.recycle(outcome);
            answered.insert(self.agents[index].setup.id);
        }
        let time_s = tick as f64 * self.plant.sampling_period_s;
        let record = plant::lockstep::apply_and_step(
            tick,
            time_s,
            self.plant.sampling_period_s,
            &mut self.vessels,
            &answered,
        );
        self.tick += 1;
        self.stats.ticks += 1;
        Ok(record)
    }

    fn deliver(&mut self, index: usize, tick: u64) {
        for link in &mut self.agents[index].links {
            link.line.deliver_up_to(tick);
        }
    }

    /// Hands `f` agent `index`'s controller and the context it would step with at the next
    /// tick (what has arrived is delivered first, as the tick would). For benchmarks.
    pub fn with_next_context<R>(
        &mut self,
        index: usize,
        f: impl FnOnce(&mut C, &StepContext<'_>) -> R,
    ) -> R {
        let tick = self.tick;
        self.deliver(index, tick);
        let state = self.vessels[index].state.clone();
        with_context(&mut self.agents[index], tick, &state, f)
    }

    /// The controller step of agent `index`; returns its broadcast and the step's outcome.
    fn compute(
        &mut self,
        index: usize,
        tick: u64,
        state: &DVector<f64>,
    ) -> Result<(Trajectory, StepOutcome), InProcessError> {
        let agent = &mut self.agents[index];
        // The agent process's step, its compute budget included.
        let budget = agent.setup.step_budget();
        let (outcome, step_time) = with_views(agent, tick, |controller, views| {
            let started = Instant::now();
            let outcome = step_core::step(controller, tick, state, views, budget);
            (outcome, started.elapsed())
        });
        let step_time_ns = u64::try_from(step_time.as_nanos()).unwrap_or(u64::MAX);
        let outcome = outcome.map_err(|source| InProcessError::Controller {
            agent: agent.setup.id,
            source,
        })?;
        agent.schedule.computed(tick, 1);
        let stats = &mut self.stats;
        stats.steps += 1;
        stats.solve_time_us += outcome.solve_time_us;
        stats.step_time_ns += step_time_ns;
        stats.budget_misses += u64::from(outcome.budget_missed);
        *stats.statuses.entry(outcome.status).or_default() += 1;
        if let Some(fallback) = outcome.fallback {
            *stats.fallbacks.entry(fallback).or_default() += 1;
        }
        let broadcast = Trajectory {
            sender: agent.setup.id,
            sent_tick: tick,
            // One process, one clock: nothing waits on a publication instant.
            published_ns: 0,
            // What the agent process sends: Chapter 6 broadcasts carry the input beside the state.
            state_dim: agent
                .controller
                .broadcast_dim(agent.setup.state_dim as usize) as u32,
            states: outcome
                .broadcast
                .iter()
                .flat_map(|x| x.iter().copied())
                .collect(),
        };
        Ok((broadcast, outcome))
    }
}

/// Hands `f` the agent's controller and what it sees at `tick` (the agent process's step core:
/// stale neighbours are cut as there), without a deadline.
fn with_context<C: Controller + ?Sized, R>(
    agent: &mut LocalAgent<C>,
    tick: u64,
    state: &DVector<f64>,
    f: impl FnOnce(&mut C, &StepContext<'_>) -> R,
) -> R {
    with_views(agent, tick, |controller, views| {
        f(
            controller,
            &StepContext {
                tick,
                state,
                neighbours: &views.neighbours,
                deadline: None,
            },
        )
    })
}

/// Hands `f` the agent's controller and the neighbours it sees at `tick`.
fn with_views<C: Controller + ?Sized, R>(
    agent: &mut LocalAgent<C>,
    tick: u64,
    f: impl FnOnce(&mut C, &step_core::Views<'_>) -> R,
) -> R {
    let age_out = step_core::age_out_for(agent.controller.as_ref(), agent.age_out_ticks);
    let heard = agent.links.iter().map(|link| Heard {
        id: link.from.get(),
        weight: link.weight,
        latest: link.line.latest(),
    });
    let views = step_core::neighbour_views(heard, tick, age_out);
    f(&mut agent.controller, &views)
}

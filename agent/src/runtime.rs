//! One agent on the bus: its state across ticks and what it does at a tick, which the lockstep
//! loop ([`crate::lockstep`]) and the real-time loop ([`crate::realtime`]) drive for every agent
//! of the process (`crate::group`).
//!
//! Per tick: take the state from the plant's tick message, move neighbours' broadcasts through
//! the delay lines, compute if the schedule says so, broadcast the predicted trajectory, then
//! answer the plant (broadcasting first means that every trajectory of tick `k` is in its
//! receivers' queues before the plant can start tick `k + 1`), and report to the coordinator.

use std::time::Duration;

use bus::{Bus, BusError, Subscriber};
use msgs::agent_to_agent::{Trajectory, TrajectoryView};
use msgs::agent_to_coordinator::{
    AgentReport, AgentTotals, SolveStatus, StepDiagnostics, StepReport,
};
use msgs::agent_to_plant::AgentToPlant;
use msgs::coordinator_to_all::AgentSetup;
use msgs::faults::LinkFault;
use msgs::VesselId;
use nalgebra::DVector;

use kind::Registry;

use crate::first_step::FirstStep;
use crate::inbox::Delivered;
use crate::outbox::Outbox;
use crate::ports::open_ports;
pub(crate) use crate::ports::{Neighbour, Ports};
use crate::schedule::Schedule;
use crate::step_core::{self, age_out_ticks, Heard, Views};
use crate::tick::MeasuredTick;
use kind::{Controller, ControllerError, StepOutcome};

pub(crate) const OPEN_TIMEOUT: Duration = Duration::from_secs(10);
/// Hundreds of processes starting at once on two cores take a while to get their setups (the
/// setup service serves a few at a time; a thousand agents need minutes).
pub(crate) const SETUP_TIMEOUT: Duration = Duration::from_secs(600);
/// Reports are a handful of numbers; totals are larger than steps but still tiny.
pub(crate) const REPORT_BYTES: usize = 128;

#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(
        "no setup for agent {agent} in run {run} within {waited:?}: wrong run id or agent id?"
    )]
    NoSetup {
        agent: VesselId,
        run: String,
        waited: Duration,
    },
    #[error("vessel {agent} is not in the fleet of run {run}")]
    NotInFleet { agent: VesselId, run: String },
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    #[error("no tick from the plant for {0:?}: the plant is gone")]
    PlantSilent(Duration),
    #[error("the run was aborted (the plant or the coordinator died)")]
    Aborted,
    #[error("an agent process needs at least one agent id")]
    NoAgents,
}

/// State of one agent across ticks.
pub(crate) struct Agent {
    pub(crate) setup: AgentSetup,
    controller: Box<dyn Controller>,
    pub(crate) schedule: Schedule,
    pub(crate) neighbours: Vec<Neighbour>,
    outbox: Outbox,
    /// Ticks after which a neighbour's last broadcast no longer counts ([`age_out_ticks`]).
    age_out_ticks: u64,
    /// A rejoining agent assumes its neighbours at the first tick it sees ([`Start::Rejoin`]).
    rejoining: bool,
    /// The tick a rejoining agent joined at: broadcasts sent before it are ignored.
    joined_at: u64,
    pub(crate) totals: AgentTotals,
    /// The last answer's input rows, refilled by the next ([`Agent::answer`]).
    answer_rows: Vec<Vec<f64>>,
    /// The last broadcast's numbers once published, refilled by the next ([`Agent::broadcast`]).
    spare_broadcast: Vec<f64>,
    /// The last tick's own state, refilled by the next ([`Agent::receive_tick`]).
    pub(crate) spare_state: Option<DVector<f64>>,
    /// A fresh start's first step, solved before `Ready` (`crate::first_step`).
    first_step: Option<FirstStep>,
    /// To build the controller anew if the first step was solved for inputs that did not come.
    kinds: Registry,
}

/// How the agent process starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// With the fleet, at `t_0`: the neighbours' first broadcasts are known (Assumption 4.3).
    Fresh,
    /// A restarted process joining a running fleet. It starts as the algorithm starts, at the
    /// first tick it sees: each neighbour is assumed to broadcast what the algorithm's first
    /// step would from the state the plant measured for it at that tick (Assumption 4.3 moved
    /// to the rejoin tick); the neighbours' next broadcasts replace that. Broadcasts sent
    /// before that tick are ignored: whether one is still in flight when the process subscribes
    /// is a race, and a lockstep run must not depend on it.
    Rejoin,
}

/// Builds the controller, opens the ports, seeds the neighbours' initial trajectories (a fresh
/// start) and says `Ready` to the plant (both clocks start this way).
pub(crate) fn prepare(
    bus: &Bus,
    setup: AgentSetup,
    start: Start,
    kinds: &Registry,
) -> Result<(Agent, Ports), AgentError> {
    let controller = crate::build_controller(&setup, kinds)?;
    let plan_len = controller
        .initial_broadcast(&DVector::from_column_slice(&setup.initial_state))
        .len();
    let broadcast_dim = controller.broadcast_dim(setup.state_dim as usize);
    let sizes = (plan_len, broadcast_dim, controller.ancillary_points());
    let (mut ports, neighbours) = open_ports(bus, &setup, sizes)?;
    let mut agent = Agent {
        outbox: Outbox::new(setup.seed, setup.id),
        setup,
        controller,
        schedule: Schedule::new(),
        neighbours,
        age_out_ticks: age_out_ticks(plan_len),
        rejoining: start == Start::Rejoin,
        joined_at: 0,
        totals: AgentTotals::default(),
        answer_rows: Vec::new(),
        spare_broadcast: Vec::new(),
        spare_state: None,
        first_step: None,
        kinds: *kinds,
    };
    if start == Start::Fresh {
        agent.seed_initial_trajectories();
        agent.solve_first_step()?;
    }
    ports.answers.send(&AgentToPlant::Ready {
        agent: agent.setup.id,
    })?;
    tracing::info!(
        controller = agent.controller.name(),
        neighbours = agent.neighbours.len(),
        ?start,
        "ready"
    );
    Ok((agent, ports))
}

impl Agent {
    /// Before the first tick: makes the shared-memory connections to the ports that appeared
    /// since (the neighbours' subscribers to this agent's broadcast and its subscribers to
    /// theirs, the coordinator's and the plant's). Left to the first send and receive, a
    /// 1000-agent fleet made them all in its first real-time tick, which was then 150-250 ms
    /// late (docs/REALTIME.md "Start of a run").
    pub(crate) fn connect(&self, ports: &Ports) -> Result<(), AgentError> {
        ports.broadcast.update_connections()?;
        ports.reports.update_connections()?;
        ports.answers.update_connections()?;
        for neighbour in &self.neighbours {
            neighbour.subscriber.update_connections()?;
        }
        Ok(())
    }

    /// A link fault on this agent's outgoing links, from the coordinator.
    pub(crate) fn link_fault(&mut self, fault: LinkFault, (from_tick, until_tick): (u64, u64)) {
        tracing::warn!(
            agent = %self.setup.id,
            ?fault,
            from_tick,
            until_tick,
            "link fault on the outgoing links"
        );
        self.outbox.add_fault(fault, from_tick, until_tick);
    }

    /// Thesis Assumption 4.3 (`tau(0) = 0`): what each neighbour broadcasts at `t_0` is known at
    /// `t_0`. Every agent runs the same algorithm, so it is computed from the neighbour's
    /// initial state, which the coordinator serves with the setup.
    pub(crate) fn seed_initial_trajectories(&mut self) {
        for (neighbour, spec) in self.neighbours.iter_mut().zip(&self.setup.neighbours) {
            let states = self
                .controller
                .initial_broadcast(&DVector::from_column_slice(&spec.initial_state));
            neighbour.line.seed(Delivered {
                sent_tick: 0,
                states,
            });
        }
    }

    /// Real time: a rejoining agent's first measurement (see [`Start::Rejoin`]; the lockstep
    /// loop does the same around its first receive).
    pub(crate) fn rejoin_at(&mut self, tick: &MeasuredTick) {
        if std::mem::take(&mut self.rejoining) {
            self.joined_at = tick.tick;
            self.assume_neighbours_at(tick);
        }
    }

    /// [`Start::Rejoin`]: neighbours not heard yet are assumed from their measured states.
    fn assume_neighbours_at(&mut self, tick: &MeasuredTick) {
        for neighbour in &mut self.neighbours {
            if neighbour.line.latest().is_some() {
                continue;
            }
            let Some(state) = tick.neighbour_state(neighbour.id) else {
                continue;
            };
            let states = self.controller.initial_broadcast(state);
            neighbour.line.seed(Delivered {
                sent_tick: tick.tick,
                states,
            });
        }
    }

    pub(crate) fn on_tick(
        &mut self,
        ports: &mut Ports,
        tick: &MeasuredTick,
    ) -> Result<(), AgentError> {
        let rejoining = std::mem::take(&mut self.rejoining);
        if rejoining {
            self.joined_at = tick.tick;
        }
        self.receive_trajectories(tick.tick)?;
        if rejoining {
            self.assume_neighbours_at(tick);
        }
        self.release_held(ports, tick.tick)?;
        let Some(state) = self.own_state(tick) else {
            return Ok(());
        };
        let due = self.schedule.is_due(tick.tick);
        if let Some(hold_ticks) = self.act(ports, tick.tick, state, due)? {
            self.schedule.computed(tick.tick, hold_ticks);
        }
        Ok(())
    }

    /// This vessel's state in a tick message (a message without it is logged and ignored).
    pub(crate) fn own_state<'t>(&self, tick: &'t MeasuredTick) -> Option<&'t DVector<f64>> {
        if tick.own_state.is_none() {
            tracing::warn!(
                tick = tick.tick,
                "no state for this vessel in the tick message"
            );
        }
        tick.own_state.as_ref()
    }

    /// Whether the agent is still to take its first measurement after a restart.
    pub(crate) fn rejoining(&self) -> bool {
        self.rejoining
    }

    /// Answers the plant's measurement of `tick`: computes if `due` (then broadcasts, answers,
    /// reports, and returns the plan's `hold_ticks`), else answers with an empty sequence.
    pub(crate) fn act(
        &mut self,
        ports: &mut Ports,
        tick: u64,
        state: &DVector<f64>,
        due: bool,
    ) -> Result<Option<u64>, AgentError> {
        if !due {
            ports.answers.send(&AgentToPlant::Done {
                agent: self.setup.id,
                tick,
                sent_ns: bus::clock::monotonic_ns(),
                inputs: vec![],
                ancillary: None,
            })?;
            ports.reports.send(&AgentReport::Step(self.skipped(tick)))?;
            return Ok(None);
        }
        let outcome = self.compute(tick, state)?;
        // A decentralised controller has nothing to tell anyone: it broadcasts nothing.
        if !outcome.broadcast.is_empty() {
            self.broadcast(ports, tick, &outcome.broadcast)?;
        }
        self.answer(ports, tick, &outcome)?;
        ports
            .reports
            .send(&AgentReport::Step(self.report(tick, &outcome)))?;
        if let Some(payload) = self.controller.diagnostics() {
            let diagnostics = StepDiagnostics {
                agent: self.setup.id,
                tick,
                payload,
            };
            ports.reports.send(&AgentReport::Diagnostics(diagnostics))?;
        }
        let hold_ticks = outcome.hold_ticks;
        self.controller.recycle(outcome);
        Ok(Some(hold_ticks))
    }

    /// Answers the plant with the outcome's inputs, in rows kept from the last answer.
    fn answer(
        &mut self,
        ports: &mut Ports,
        tick: u64,
        outcome: &StepOutcome,
    ) -> Result<(), AgentError> {
        let mut inputs = std::mem::take(&mut self.answer_rows);
        inputs.resize_with(outcome.inputs.len(), Vec::new);
        for (row, input) in inputs.iter_mut().zip(&outcome.inputs) {
            row.clear();
            row.extend_from_slice(input.as_slice());
        }
        let answer = AgentToPlant::Done {
            agent: self.setup.id,
            tick,
            sent_ns: bus::clock::monotonic_ns(),
            inputs,
            ancillary: outcome.ancillary.clone(),
        };
        ports.answers.send(&answer)?;
        if let AgentToPlant::Done { inputs, .. } = answer {
            self.answer_rows = inputs;
        }
        Ok(())
    }

    fn compute(&mut self, tick: u64, state: &DVector<f64>) -> Result<StepOutcome, AgentError> {
        let views = neighbour_views(
            &self.neighbours,
            self.controller.as_ref(),
            self.age_out_ticks,
            tick,
        );
        self.totals.aged_out += views.aged_out as u64;
        let outcome = match self
            .first_step
            .take()
            .map(|first| first.answer(tick, state, &views))
        {
            Some(Some(outcome)) => outcome,
            unanswered => {
                if unanswered.is_some() {
                    tracing::info!(tick, "the first step was solved ahead for other inputs: the controller is built anew");
                    self.controller = crate::build_controller(&self.setup, &self.kinds)?;
                }
                let budget = self.setup.step_budget();
                step_core::step(self.controller.as_mut(), tick, state, &views, budget)?
            }
        };
        self.totals.budget_misses += u64::from(outcome.budget_missed);
        if let Some(fallback) = outcome.fallback {
            tracing::warn!(tick, status = ?outcome.status, ?fallback, "solver gave no usable solution; fallback applied");
        }
        Ok(outcome)
    }

    /// A fresh start: the step at tick 0 from the initial state and the seeded neighbours
    /// (`crate::first_step`), before the plant ticks.
    fn solve_first_step(&mut self) -> Result<(), AgentError> {
        let state = DVector::from_column_slice(&self.setup.initial_state);
        let views = neighbour_views(
            &self.neighbours,
            self.controller.as_ref(),
            self.age_out_ticks,
            0,
        );
        let budget = self.setup.step_budget();
        let outcome = step_core::step(self.controller.as_mut(), 0, &state, &views, budget)?;
        self.first_step = Some(FirstStep::new(&state, &views, outcome));
        Ok(())
    }

    /// Drains every neighbour's queue into its delay line and delivers what is due.
    fn receive_trajectories(&mut self, tick: u64) -> Result<(), AgentError> {
        let state_dim = self.broadcast_state_dim();
        for neighbour in &mut self.neighbours {
            let line = &mut neighbour.line;
            let joined_at = self.joined_at;
            drain_valid(
                (&neighbour.subscriber, neighbour.id, state_dim),
                &mut self.totals,
                |trajectory| {
                    // See [`Start::Rejoin`]: what was sent before the rejoin tick is ignored.
                    if trajectory.sent_tick >= joined_at {
                        line.push(trajectory);
                    }
                },
            )?;
            self.totals.trajectories_delivered += neighbour.line.deliver_up_to(tick);
        }
        Ok(())
    }

    /// Length of each broadcast state (a trajectory of another length is refused).
    pub(crate) fn broadcast_state_dim(&self) -> u32 {
        self.controller.broadcast_dim(self.setup.state_dim as usize) as u32
    }

    fn broadcast(
        &mut self,
        ports: &mut Ports,
        tick: u64,
        states: &[DVector<f64>],
    ) -> Result<(), AgentError> {
        let mut flat = std::mem::take(&mut self.spare_broadcast);
        flat.clear();
        flat.extend(states.iter().flat_map(|x| x.iter().copied()));
        let message = Trajectory {
            sender: self.setup.id,
            sent_tick: tick,
            // Stamped when the outbox lets it go (`release_held`).
            published_ns: 0,
            state_dim: self.controller.broadcast_dim(self.setup.state_dim as usize) as u32,
            states: flat,
        };
        self.outbox.post(tick, message);
        self.totals.trajectories_sent += 1;
        self.release_held(ports, tick)
    }

    /// Publishes what the outbox lets go at `tick` (everything, unless a link fault holds or
    /// drops messages).
    pub(crate) fn release_held(&mut self, ports: &mut Ports, tick: u64) -> Result<(), AgentError> {
        for mut message in self.outbox.due(tick) {
            message.published_ns = bus::clock::monotonic_ns();
            ports.broadcast.send(&message)?;
            self.spare_broadcast = message.states;
        }
        self.totals.dropped_by_fault = self.outbox.dropped;
        self.totals.delayed_by_fault = self.outbox.delayed;
        Ok(())
    }

    fn report(&self, tick: u64, outcome: &StepOutcome) -> StepReport {
        StepReport {
            agent: self.setup.id,
            tick,
            triggered: true,
            solve_time_us: outcome.solve_time_us,
            status: outcome.status,
            cost: outcome.cost,
            fallback: outcome.fallback,
            hold_ticks: u32::try_from(outcome.hold_ticks).unwrap_or(u32::MAX),
            consistency_active: outcome.consistency_active,
            budget_missed: outcome.budget_missed,
        }
    }

    fn skipped(&self, tick: u64) -> StepReport {
        StepReport {
            agent: self.setup.id,
            tick,
            triggered: false,
            solve_time_us: 0,
            status: SolveStatus::Skipped,
            cost: 0.0,
            fallback: None,
            hold_ticks: 0,
            consistency_active: false,
            budget_missed: false,
        }
    }
}

/// What the controller sees of `neighbours` at `tick` ([`step_core::neighbour_views`]).
fn neighbour_views<'a>(
    neighbours: &'a [Neighbour],
    controller: &dyn Controller,
    age_out_ticks: u64,
    tick: u64,
) -> Views<'a> {
    let age_out = step_core::age_out_for(controller, age_out_ticks);
    let heard = neighbours.iter().map(|n| Heard {
        id: n.id.get(),
        weight: n.weight,
        latest: n.line.latest(),
    });
    step_core::neighbour_views(heard, tick, age_out)
}

/// Takes every trajectory waiting on a neighbour's subscriber, hands the valid ones (right
/// sender, right state dimension) to `take` and counts the others as dropped.
pub(crate) fn drain_valid(
    (subscriber, sender, state_dim): (&Subscriber, VesselId, u32),
    totals: &mut AgentTotals,
    mut take: impl FnMut(&TrajectoryView<'_>),
) -> Result<(), AgentError> {
    // Read in place: the states go straight from shared memory into the delay line's vectors.
    while let Some(payload) = subscriber.receive_payload()? {
        match payload.decode::<TrajectoryView>() {
            Ok(trajectory) if trajectory.sender == sender && trajectory.state_dim == state_dim => {
                take(&trajectory);
            }
            Ok(trajectory) => {
                totals.dropped_invalid += 1;
                tracing::warn!(sender = %trajectory.sender, "trajectory with wrong sender or dimension dropped");
            }
            Err(error) => {
                totals.dropped_invalid += 1;
                tracing::warn!(%error, neighbour = %sender, "invalid trajectory dropped");
            }
        }
    }
    Ok(())
}

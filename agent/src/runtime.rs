//! The agent process's loop over the bus (lockstep mode).
//!
//! Per tick: take the state from the plant's tick message, move neighbours' broadcasts through
//! the delay lines, compute if the schedule says so, broadcast the predicted trajectory, then
//! answer the plant (broadcasting first means that every trajectory of tick `k` is in its
//! receivers' queues before the plant can start tick `k + 1`), and report to the coordinator.

use std::time::{Duration, Instant};

use bus::{Bus, BusError, Publisher, ServiceHandle, Subscriber, Topic};
use msgs::agent_to_agent::Trajectory;
use msgs::agent_to_coordinator::{AgentReport, AgentTotals, SolveStatus, StepReport};
use msgs::agent_to_plant::AgentToPlant;
use msgs::coordinator_to_all::{AgentSetup, ControllerSetup, Setup};
use msgs::plant_to_agent::{PlantTick, RunPhase};
use msgs::VesselId;
use nalgebra::DVector;

use crate::controller::{
    self, Controller, ControllerError, NeighbourInfo, StepContext, StepOutcome,
};
use crate::inbox::{link_rng, DelayLine, Delivered};
use crate::schedule::Schedule;

pub(crate) const OPEN_TIMEOUT: Duration = Duration::from_secs(10);
/// Hundreds of processes starting at once on two cores take a while to get their setups (the
/// setup service serves a few at a time; a thousand agents need minutes).
const SETUP_TIMEOUT: Duration = Duration::from_secs(600);
/// Longest wait for the plant's tick between checks of the silence limit; a tick wakes the agent
/// at once (the tick topic has a paired event service).
const POLL: Duration = Duration::from_millis(10);
/// Polling period before the first tick, while the rest of the fleet starts.
pub(crate) const STARTUP_POLL: Duration = Duration::from_millis(2);
/// How often an agent repeats `Ready` until the plant starts ticking.
/// How long an agent waits, after its totals, for the coordinator to confirm collection.
const COLLECT_TIMEOUT: Duration = Duration::from_secs(15);
/// Reports are a handful of numbers; totals are larger than steps but still tiny.
const REPORT_BYTES: usize = 128;
pub(crate) const READY_REPEAT: Duration = Duration::from_millis(100);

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
}

pub(crate) struct Neighbour {
    pub(crate) id: VesselId,
    weight: f64,
    pub(crate) line: DelayLine,
    pub(crate) subscriber: Subscriber,
}

pub(crate) struct Ports {
    _services: Vec<ServiceHandle>,
    pub(crate) ticks: Subscriber,
    pub(crate) answers: Publisher,
    reports: Publisher,
    broadcast: Publisher,
    control: Subscriber,
}

/// Receives this agent's part of the scenario; fails clearly when the run or id is wrong.
pub fn receive_setup(bus: &Bus, agent: VesselId) -> Result<AgentSetup, AgentError> {
    let no_setup = |waited| AgentError::NoSetup {
        agent,
        run: bus.run().to_string(),
        waited,
    };
    let service = bus
        .open_service(&Topic::Setup, OPEN_TIMEOUT)
        .map_err(|error| match error {
            BusError::ServiceMissing { .. } => no_setup(OPEN_TIMEOUT),
            other => AgentError::Bus(other),
        })?;
    let subscriber = service.subscriber_waiting(bus, SETUP_TIMEOUT)?;
    // The plant's part lists the whole fleet: seeing it without this id settles the question
    // at once instead of waiting for the timeout.
    let own = |setup: Setup| match setup {
        Setup::Agent(setup) if setup.id == agent && &setup.run == bus.run() => Some(Ok(*setup)),
        Setup::Plant(plant)
            if &plant.run == bus.run() && plant.vessels.iter().all(|v| v.id != agent) =>
        {
            Some(Err(AgentError::NotInFleet {
                agent,
                run: bus.run().to_string(),
            }))
        }
        _ => None,
    };
    bus.wait_for(&subscriber, SETUP_TIMEOUT, own)?
        .unwrap_or_else(|| Err(no_setup(SETUP_TIMEOUT)))
}

/// `plan_len`: states in a broadcast (and, at most, inputs in a sequence), to size the ports.
/// The largest ancillary plan this agent can send (to size its answer port).
fn largest_ancillary(setup: &AgentSetup) -> Option<msgs::tube_platoon::AncillaryPlan> {
    let ControllerSetup::TubePlatoon(platoon) = &setup.controller else {
        return None;
    };
    let n = setup.state_dim as usize;
    Some(msgs::tube_platoon::AncillaryPlan {
        nominal_states: vec![vec![0.0; n]; platoon.plan_points as usize],
        gain: vec![vec![0.0; n]; setup.input_dim as usize],
    })
}

fn open_ports(
    bus: &Bus,
    setup: &AgentSetup,
    (plan_len, broadcast_dim): (usize, usize),
) -> Result<(Ports, Vec<Neighbour>), AgentError> {
    let open = |topic: Topic| bus.open_service(&topic, OPEN_TIMEOUT);
    let tick_service = open(Topic::PlantTick)?;
    let answer_service = open(Topic::AgentToPlant)?;
    let report_service = open(Topic::AgentReport)?;
    let own_trajectory = open(Topic::Trajectory(setup.id))?;
    let control_service = open(Topic::Control)?;
    let mut neighbours = Vec::with_capacity(setup.neighbours.len());
    let mut services = Vec::new();
    for neighbour in &setup.neighbours {
        let service = open(Topic::Trajectory(neighbour.id))?;
        neighbours.push(Neighbour {
            id: neighbour.id,
            weight: neighbour.weight,
            line: DelayLine::new(
                neighbour.delay,
                link_rng(setup.seed, neighbour.id, setup.id),
            ),
            subscriber: service.subscriber()?,
        });
        services.push(service);
    }
    let ports = Ports {
        control: control_service.subscriber()?,
        ticks: tick_service.subscriber()?,
        answers: answer_service.publisher(msgs::encoded_len(&AgentToPlant::Done {
            agent: setup.id,
            tick: u64::MAX,
            inputs: vec![vec![0.0; setup.input_dim as usize]; plan_len],
            ancillary: largest_ancillary(setup),
        }))?,
        reports: report_service.publisher(REPORT_BYTES)?,
        broadcast: own_trajectory.publisher(msgs::encoded_len(&Trajectory {
            sender: setup.id,
            sent_tick: u64::MAX,
            state_dim: broadcast_dim as u32,
            states: vec![0.0; plan_len * broadcast_dim],
        }))?,
        _services: {
            services.extend([
                tick_service,
                answer_service,
                report_service,
                own_trajectory,
                control_service,
            ]);
            services
        },
    };
    Ok((ports, neighbours))
}

/// State of one agent across ticks.
pub(crate) struct Agent {
    pub(crate) setup: AgentSetup,
    controller: Box<dyn Controller>,
    pub(crate) schedule: Schedule,
    pub(crate) neighbours: Vec<Neighbour>,
    pub(crate) totals: AgentTotals,
}

/// Runs the agent until the plant says the run is over.
pub fn run(bus: &Bus, setup: AgentSetup) -> Result<AgentTotals, AgentError> {
    let (mut agent, mut ports) = prepare(bus, setup)?;

    let silence_limit = Duration::from_millis(3 * agent.setup.tick_deadline_ms + 10_000);
    // Before the first tick the plant is waiting for the whole fleet to be ready, which takes
    // as long as the plant's own start-up limit.
    let startup_limit = Duration::from_millis(agent.setup.startup_timeout_ms) + silence_limit;
    let mut last_tick = Instant::now();
    let mut last_ready = Instant::now();
    let mut ticking = false;
    loop {
        // The answer service keeps no history: until the first tick shows that the plant heard
        // us, say `Ready` again now and then (the plant may have subscribed after our first one).
        if !ticking && last_ready.elapsed() > READY_REPEAT {
            ports.answers.send(&AgentToPlant::Ready {
                agent: agent.setup.id,
            })?;
            last_ready = Instant::now();
        }
        match ports.ticks.receive::<PlantTick>()? {
            Some(Ok(tick)) if tick.phase == RunPhase::Finished => break,
            Some(Ok(tick)) => {
                ticking = true;
                agent.on_tick(&mut ports, &tick)?;
                last_tick = Instant::now();
            }
            Some(Err(error)) => {
                agent.totals.dropped_invalid += 1;
                tracing::warn!(%error, "dropped an invalid tick message");
            }
            None if ticking && last_tick.elapsed() > silence_limit => {
                return Err(AgentError::PlantSilent(silence_limit))
            }
            None if !ticking && last_tick.elapsed() > startup_limit => {
                return Err(AgentError::PlantSilent(startup_limit))
            }
            // Agents still starting need the cores: wait politely until the plant ticks.
            None if !ticking => bus.wait_for_message(&ports.ticks, STARTUP_POLL)?,
            None => bus.wait_for_message(&ports.ticks, POLL)?,
        }
    }
    finish(bus, &mut ports, agent)
}

/// Sends the totals and waits until the coordinator has read everything.
pub(crate) fn finish(
    bus: &Bus,
    ports: &mut Ports,
    agent: Agent,
) -> Result<AgentTotals, AgentError> {
    let finished = AgentReport::Finished {
        agent: agent.setup.id,
        pid: std::process::id(),
        totals: agent.totals.clone(),
    };
    ports.reports.send(&finished)?;
    if !bus.wait_until_collected(&ports.control, COLLECT_TIMEOUT)? {
        tracing::warn!(timeout = ?COLLECT_TIMEOUT, "the coordinator did not confirm collection; leaving anyway");
    }
    tracing::info!(totals = ?agent.totals, "run finished");
    Ok(agent.totals)
}

/// Builds the controller, opens the ports, seeds the neighbours' initial trajectories and
/// says `Ready` to the plant (both clocks start this way).
pub(crate) fn prepare(bus: &Bus, setup: AgentSetup) -> Result<(Agent, Ports), AgentError> {
    let controller = controller::build(&crate::controller_params(&setup))?;
    let plan_len = controller
        .initial_broadcast(&DVector::from_column_slice(&setup.initial_state))
        .len();
    let broadcast_dim = controller.broadcast_dim(setup.state_dim as usize);
    let (mut ports, neighbours) = open_ports(bus, &setup, (plan_len, broadcast_dim))?;
    let mut agent = Agent {
        setup,
        controller,
        schedule: Schedule::new(),
        neighbours,
        totals: AgentTotals::default(),
    };
    agent.seed_initial_trajectories();
    ports.answers.send(&AgentToPlant::Ready {
        agent: agent.setup.id,
    })?;
    tracing::info!(
        controller = agent.controller.name(),
        neighbours = agent.neighbours.len(),
        "ready"
    );
    Ok((agent, ports))
}

impl Agent {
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

    fn on_tick(&mut self, ports: &mut Ports, tick: &PlantTick) -> Result<(), AgentError> {
        self.receive_trajectories(tick.tick)?;
        let Some(state) = self.own_state(tick) else {
            return Ok(());
        };
        let due = self.schedule.is_due(tick.tick);
        if let Some(hold_ticks) = self.act(ports, tick.tick, &state, due)? {
            self.schedule.computed(tick.tick, hold_ticks);
        }
        Ok(())
    }

    /// This vessel's state in a tick message (a message without it is logged and ignored).
    pub(crate) fn own_state(&self, tick: &PlantTick) -> Option<DVector<f64>> {
        let state = tick.state_of(self.setup.id).map(DVector::from_column_slice);
        if state.is_none() {
            tracing::warn!(
                tick = tick.tick,
                "no state for this vessel in the tick message"
            );
        }
        state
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
        let inputs = outcome
            .inputs
            .iter()
            .map(|u| u.as_slice().to_vec())
            .collect();
        ports.answers.send(&AgentToPlant::Done {
            agent: self.setup.id,
            tick,
            inputs,
            ancillary: outcome.ancillary.clone(),
        })?;
        ports
            .reports
            .send(&AgentReport::Step(self.report(tick, &outcome)))?;
        if let Some(diagnostics) = self.controller.diagnostics() {
            ports.reports.send(&AgentReport::Diagnostics(diagnostics))?;
        }
        Ok(Some(outcome.hold_ticks))
    }

    fn compute(&mut self, tick: u64, state: &DVector<f64>) -> Result<StepOutcome, AgentError> {
        let views: Vec<NeighbourInfo<'_>> = self
            .neighbours
            .iter()
            .filter_map(|n| {
                n.line.latest().map(|d| NeighbourInfo {
                    id: n.id.get(),
                    weight: n.weight,
                    sent_tick: d.sent_tick,
                    states: &d.states,
                })
            })
            .collect();
        let outcome = self.controller.step(&StepContext {
            tick,
            state,
            neighbours: &views,
        })?;
        if let Some(fallback) = outcome.fallback {
            tracing::warn!(tick, status = ?outcome.status, ?fallback, "solver gave no usable solution; fallback applied");
        }
        Ok(outcome)
    }

    /// Drains every neighbour's queue into its delay line and delivers what is due.
    fn receive_trajectories(&mut self, tick: u64) -> Result<(), AgentError> {
        let state_dim = self.broadcast_state_dim();
        for neighbour in &mut self.neighbours {
            let line = &mut neighbour.line;
            drain_valid(
                (&neighbour.subscriber, neighbour.id, state_dim),
                &mut self.totals,
                |trajectory| line.push(trajectory),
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
        let flat = states.iter().flat_map(|x| x.iter().copied()).collect();
        let message = Trajectory {
            sender: self.setup.id,
            sent_tick: tick,
            state_dim: self.controller.broadcast_dim(self.setup.state_dim as usize) as u32,
            states: flat,
        };
        ports.broadcast.send(&message)?;
        self.totals.trajectories_sent += 1;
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
        }
    }
}

/// Takes every trajectory waiting on a neighbour's subscriber, hands the valid ones (right
/// sender, right state dimension) to `take` and counts the others as dropped.
pub(crate) fn drain_valid(
    (subscriber, sender, state_dim): (&Subscriber, VesselId, u32),
    totals: &mut AgentTotals,
    mut take: impl FnMut(&Trajectory),
) -> Result<(), AgentError> {
    while let Some(received) = subscriber.receive::<Trajectory>()? {
        match received {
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

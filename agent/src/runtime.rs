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
use msgs::coordinator_to_all::{AgentSetup, ControllerSetup, RunControl, Setup};
use msgs::plant_to_agent::{PlantTick, RunPhase};
use msgs::VesselId;
use nalgebra::DVector;

use crate::controller::{
    self, Controller, ControllerError, NeighbourInfo, StepContext, StepOutcome,
};
use crate::inbox::{link_rng, DelayLine, Delivered};
use crate::outbox::Outbox;
use crate::schedule::Schedule;

const OPEN_TIMEOUT: Duration = Duration::from_secs(10);
/// Hundreds of processes starting at once on two cores take a while to get their setups (the
/// setup service serves a few at a time; a thousand agents need minutes).
const SETUP_TIMEOUT: Duration = Duration::from_secs(600);
/// Longest wait for the plant's tick between checks of the silence limit; a tick wakes the agent
/// at once (the tick topic has a paired event service).
const POLL: Duration = Duration::from_millis(10);
/// Polling period before the first tick, while the rest of the fleet starts.
const STARTUP_POLL: Duration = Duration::from_millis(2);
/// How often an agent repeats `Ready` until the plant starts ticking.
/// How long an agent waits, after its totals, for the coordinator to confirm collection.
const COLLECT_TIMEOUT: Duration = Duration::from_secs(15);
/// Reports are a handful of numbers; totals are larger than steps but still tiny.
const REPORT_BYTES: usize = 128;
const READY_REPEAT: Duration = Duration::from_millis(100);
/// How long without a tick before the agent asks iceoryx2 whether the plant is still alive.
const WATCH_PERIOD: Duration = Duration::from_millis(300);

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
    #[error("the plant died (iceoryx2 reports its node dead)")]
    PlantDied,
    #[error("the run was aborted (the plant or the coordinator died)")]
    Aborted,
}

struct Neighbour {
    id: VesselId,
    weight: f64,
    line: DelayLine,
    subscriber: Subscriber,
}

struct Ports {
    _services: Vec<ServiceHandle>,
    ticks: Subscriber,
    answers: Publisher,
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
struct Agent {
    setup: AgentSetup,
    controller: Box<dyn Controller>,
    schedule: Schedule,
    neighbours: Vec<Neighbour>,
    outbox: Outbox,
    /// Ticks after which a neighbour's last broadcast no longer counts ([`age_out_ticks`]).
    age_out_ticks: u64,
    /// A rejoining agent assumes its neighbours at the first tick it sees ([`Start::Rejoin`]).
    rejoining: bool,
    /// The tick a rejoining agent joined at: broadcasts sent before it are ignored.
    joined_at: u64,
    totals: AgentTotals,
}

impl Neighbour {
    fn view<'a>(&self, delivered: &'a Delivered) -> NeighbourInfo<'a> {
        NeighbourInfo {
            id: self.id.get(),
            weight: self.weight,
            sent_tick: delivered.sent_tick,
            states: &delivered.states,
        }
    }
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

/// A neighbour's broadcast older than this many ticks is left out of the problem (if the
/// controller allows): past its own length it holds nothing but the extension rule, and with a
/// dead or frozen neighbour it never gets fresher. The bound is the broadcast's length.
pub fn age_out_ticks(broadcast_len: usize) -> u64 {
    broadcast_len.max(1) as u64
}

/// Runs the agent until the plant says the run is over.
pub fn run(bus: &Bus, setup: AgentSetup, start: Start) -> Result<AgentTotals, AgentError> {
    let controller = controller::build(&crate::controller_params(&setup))?;
    let plan_len = controller
        .initial_broadcast(&DVector::from_column_slice(&setup.initial_state))
        .len();
    let broadcast_dim = controller.broadcast_dim(setup.state_dim as usize);
    let (mut ports, neighbours) = open_ports(bus, &setup, (plan_len, broadcast_dim))?;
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
    };
    if start == Start::Fresh {
        agent.seed_initial_trajectories();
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
    agent.tick_loop(bus, &mut ports)?;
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

/// The newest of the tick messages waiting, and whether the run is over.
enum Latest {
    Nothing,
    Tick(PlantTick),
    Finished,
}

impl Agent {
    /// Every tick until the plant says the run is over (or it, or the coordinator, is gone).
    fn tick_loop(&mut self, bus: &Bus, ports: &mut Ports) -> Result<(), AgentError> {
        let silence_limit = Duration::from_millis(3 * self.setup.tick_deadline_ms + 10_000);
        // Before the first tick the plant is waiting for the whole fleet to be ready, which
        // takes as long as the plant's own start-up limit.
        let startup_limit = Duration::from_millis(self.setup.startup_timeout_ms) + silence_limit;
        let mut last_tick = Instant::now();
        let mut last_ready = Instant::now();
        let mut last_watch = Instant::now();
        let mut ticking = false;
        loop {
            // The answer service keeps no history: until the first tick shows that the plant
            // heard us, say `Ready` again now and then (it may have subscribed after our first).
            if !ticking && last_ready.elapsed() > READY_REPEAT {
                ports.answers.send(&AgentToPlant::Ready {
                    agent: self.setup.id,
                })?;
                last_ready = Instant::now();
            }
            self.read_control(ports)?;
            match self.latest_tick(ports)? {
                Latest::Finished => return Ok(()),
                Latest::Tick(tick) => {
                    ticking = true;
                    self.on_tick(ports, &tick)?;
                    last_tick = Instant::now();
                    continue;
                }
                Latest::Nothing => {}
            }
            let quiet = last_tick.elapsed();
            if quiet
                > if ticking {
                    silence_limit
                } else {
                    startup_limit
                }
            {
                return Err(AgentError::PlantSilent(quiet));
            }
            // A quiet plant may be a dead one: ask iceoryx2 now and then.
            if ticking && quiet > WATCH_PERIOD && last_watch.elapsed() > WATCH_PERIOD {
                last_watch = Instant::now();
                if !bus.process_alive("plant")? {
                    return Err(AgentError::PlantDied);
                }
            }
            // Agents still starting need the cores: wait politely until the plant ticks.
            let poll = if ticking { POLL } else { STARTUP_POLL };
            bus.wait_for_message(&ports.ticks, poll)?;
        }
    }

    /// Drains the tick queue: after a stall several ticks wait, and only the newest matters
    /// (the plant has moved on; answering old ticks would only keep the agent behind).
    fn latest_tick(&mut self, ports: &Ports) -> Result<Latest, AgentError> {
        let mut latest = Latest::Nothing;
        while let Some(received) = ports.ticks.receive::<PlantTick>()? {
            match received {
                Ok(tick) => match tick.phase {
                    RunPhase::Finished => return Ok(Latest::Finished),
                    RunPhase::Aborted => return Err(AgentError::Aborted),
                    RunPhase::Running => {
                        if matches!(latest, Latest::Tick(_)) {
                            self.totals.ticks_skipped += 1;
                        }
                        latest = Latest::Tick(tick);
                    }
                },
                Err(error) => {
                    self.totals.dropped_invalid += 1;
                    tracing::warn!(%error, "dropped an invalid tick message");
                }
            }
        }
        Ok(latest)
    }

    /// Run control during the run: link faults on this agent, and the end of a broken run.
    fn read_control(&mut self, ports: &Ports) -> Result<(), AgentError> {
        while let Some(received) = ports.control.receive::<RunControl>()? {
            match received {
                Ok(RunControl::Abort) => return Err(AgentError::Aborted),
                Ok(RunControl::LinkFault {
                    agent,
                    fault,
                    from_tick,
                    until_tick,
                }) if agent == self.setup.id => {
                    tracing::warn!(
                        ?fault,
                        from_tick,
                        until_tick,
                        "link fault on the outgoing links"
                    );
                    self.outbox.add_fault(fault, from_tick, until_tick);
                }
                Ok(_) => {}
                Err(error) => {
                    self.totals.dropped_invalid += 1;
                    tracing::warn!(%error, "dropped an invalid control message");
                }
            }
        }
        Ok(())
    }

    /// Thesis Assumption 4.3 (`tau(0) = 0`): what each neighbour broadcasts at `t_0` is known at
    /// `t_0`. Every agent runs the same algorithm, so it is computed from the neighbour's
    /// initial state, which the coordinator serves with the setup.
    fn seed_initial_trajectories(&mut self) {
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

    /// [`Start::Rejoin`]: neighbours not heard yet are assumed from their measured states.
    fn assume_neighbours_at(&mut self, tick: &PlantTick) {
        for neighbour in &mut self.neighbours {
            if neighbour.line.latest().is_some() {
                continue;
            }
            let Some(state) = tick.state_of(neighbour.id) else {
                continue;
            };
            let states = self
                .controller
                .initial_broadcast(&DVector::from_column_slice(state));
            neighbour.line.seed(Delivered {
                sent_tick: tick.tick,
                states,
            });
        }
    }

    fn on_tick(&mut self, ports: &mut Ports, tick: &PlantTick) -> Result<(), AgentError> {
        let rejoining = std::mem::take(&mut self.rejoining);
        if rejoining {
            self.joined_at = tick.tick;
        }
        self.receive_trajectories(tick.tick)?;
        if rejoining {
            self.assume_neighbours_at(tick);
        }
        self.release_held(ports, tick.tick)?;
        let Some(state) = tick.state_of(self.setup.id) else {
            tracing::warn!(
                tick = tick.tick,
                "no state for this vessel in the tick message"
            );
            return Ok(());
        };
        let state = DVector::from_column_slice(state);
        if !self.schedule.is_due(tick.tick) {
            ports.answers.send(&AgentToPlant::Done {
                agent: self.setup.id,
                tick: tick.tick,
                inputs: vec![],
                ancillary: None,
            })?;
            return ports
                .reports
                .send(&AgentReport::Step(self.skipped(tick.tick)))
                .map_err(Into::into);
        }
        let outcome = self.compute(tick.tick, &state)?;
        self.schedule.computed(tick.tick, outcome.hold_ticks);
        // A decentralised controller has nothing to tell anyone: it broadcasts nothing.
        if !outcome.broadcast.is_empty() {
            self.broadcast(ports, tick.tick, &outcome.broadcast)?;
        }
        let inputs = outcome
            .inputs
            .iter()
            .map(|u| u.as_slice().to_vec())
            .collect();
        ports.answers.send(&AgentToPlant::Done {
            agent: self.setup.id,
            tick: tick.tick,
            inputs,
            ancillary: outcome.ancillary.clone(),
        })?;
        ports
            .reports
            .send(&AgentReport::Step(self.report(tick.tick, &outcome)))?;
        if let Some(diagnostics) = self.controller.diagnostics() {
            ports.reports.send(&AgentReport::Diagnostics(diagnostics))?;
        }
        Ok(())
    }

    fn compute(&mut self, tick: u64, state: &DVector<f64>) -> Result<StepOutcome, AgentError> {
        let age_out = self
            .controller
            .drops_aged_neighbours()
            .then_some(self.age_out_ticks);
        let fresh =
            |sent_tick: u64| age_out.is_none_or(|bound| tick.saturating_sub(sent_tick) <= bound);
        let known = self
            .neighbours
            .iter()
            .filter(|n| n.line.latest().is_some())
            .count();
        let views: Vec<NeighbourInfo<'_>> = self
            .neighbours
            .iter()
            .filter_map(|n| {
                n.line
                    .latest()
                    .filter(|d| fresh(d.sent_tick))
                    .map(|d| n.view(d))
            })
            .collect();
        // Never age out the last ones: with every neighbour dead or frozen, their old plans
        // (extended by the algorithm's rule) are still better than none.
        let views = if views.is_empty() && known > 0 {
            self.neighbours
                .iter()
                .filter_map(|n| n.line.latest().map(|d| n.view(d)))
                .collect()
        } else {
            views
        };
        self.totals.aged_out += (known - views.len()) as u64;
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
        let state_dim = self.controller.broadcast_dim(self.setup.state_dim as usize) as u32;
        for neighbour in &mut self.neighbours {
            while let Some(received) = neighbour.subscriber.receive::<Trajectory>()? {
                match received {
                    Ok(trajectory) if trajectory.sent_tick < self.joined_at => {}
                    Ok(trajectory)
                        if trajectory.sender == neighbour.id
                            && trajectory.state_dim == state_dim =>
                    {
                        neighbour.line.push(&trajectory);
                    }
                    Ok(trajectory) => {
                        self.totals.dropped_invalid += 1;
                        tracing::warn!(sender = %trajectory.sender, "trajectory with wrong sender or dimension dropped");
                    }
                    Err(error) => {
                        self.totals.dropped_invalid += 1;
                        tracing::warn!(%error, neighbour = %neighbour.id, "invalid trajectory dropped");
                    }
                }
            }
            self.totals.trajectories_delivered += neighbour.line.deliver_up_to(tick);
        }
        Ok(())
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
        self.outbox.post(tick, message);
        self.totals.trajectories_sent += 1;
        self.release_held(ports, tick)
    }

    /// Publishes what the outbox lets go at `tick` (everything, unless a link fault holds or
    /// drops messages).
    fn release_held(&mut self, ports: &mut Ports, tick: u64) -> Result<(), AgentError> {
        for message in self.outbox.due(tick) {
            ports.broadcast.send(&message)?;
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

//! An agent process's ports on the bus: the setups of its agents from the coordinator, the
//! inputs its agents share (the plant's ticks, run control), and each agent's own services and
//! its neighbours' subscriptions with their delay lines.

use bus::{Bus, BusError, Publisher, ServiceHandle, Shard, Subscriber, Topic};
use msgs::agent_to_agent::Trajectory;
use msgs::agent_to_plant::{AgentToPlant, AncillaryPlan};
use msgs::coordinator_to_all::{AgentSetup, Setup, SetupAddress};
use msgs::VesselId;

use crate::inbox::{link_rng, DelayLine};
use crate::runtime::{AgentError, OPEN_TIMEOUT, REPORT_BYTES, SETUP_TIMEOUT};

pub(crate) struct Neighbour {
    pub(crate) id: VesselId,
    pub(crate) weight: f64,
    pub(crate) line: DelayLine,
    pub(crate) subscriber: Subscriber,
}

/// One agent's own ports: what it sends.
pub(crate) struct Ports {
    pub(crate) _services: Vec<ServiceHandle>,
    pub(crate) answers: Publisher,
    pub(crate) reports: Publisher,
    pub(crate) broadcast: Publisher,
}

/// What every agent of a process receives alike, received once for all of them: the plant's
/// ticks and run control. A thousand agents in a handful of processes wake a handful of
/// processes at a tick, not a thousand.
pub(crate) struct Inputs {
    pub(crate) _services: [ServiceHandle; 2],
    pub(crate) ticks: Subscriber,
    pub(crate) control: Subscriber,
}

/// Opens the inputs the agents of a process share.
pub(crate) fn open_inputs(bus: &Bus) -> Result<Inputs, AgentError> {
    let tick_service = bus.open_service(&Topic::PlantTick, OPEN_TIMEOUT)?;
    let control_service = bus.open_service(&Topic::Control, OPEN_TIMEOUT)?;
    Ok(Inputs {
        ticks: tick_service.subscriber()?,
        control: control_service.subscriber()?,
        _services: [tick_service, control_service],
    })
}

/// Receives the parts of the scenario of `agents`, in their order; fails clearly when the run
/// or an id is wrong.
pub fn receive_setups(bus: &Bus, agents: &[VesselId]) -> Result<Vec<AgentSetup>, AgentError> {
    let first = agents.first().copied().ok_or(AgentError::NoAgents)?;
    let no_setup = |waited, agent| AgentError::NoSetup {
        agent,
        run: bus.run().to_string(),
        waited,
    };
    let service = bus
        .open_service(&Topic::Setup, OPEN_TIMEOUT)
        .map_err(|error| match error {
            BusError::ServiceMissing { .. } => no_setup(OPEN_TIMEOUT, first),
            other => AgentError::Bus(other),
        })?;
    let subscriber = service.subscriber_waiting(bus, SETUP_TIMEOUT)?;
    let run = bus.run();
    let mut setups: Vec<Option<AgentSetup>> = agents.iter().map(|_| None).collect();
    let mut missing = agents.len();
    // The plant's part lists the whole fleet: seeing it without one of the ids settles the
    // question at once instead of waiting for the timeout. Other agents' parts are not decoded.
    let mut settles = |setup: Setup| match setup {
        Setup::Agent(setup) if &setup.run == run => {
            let slot = agents.iter().position(|a| *a == setup.id)?;
            if setups[slot].is_none() {
                setups[slot] = Some(*setup);
                missing -= 1;
            }
            (missing == 0).then_some(Ok(()))
        }
        Setup::Plant(plant) if &plant.run == run => {
            let absent = agents
                .iter()
                .find(|a| plant.vessels.iter().all(|v| v.id != **a))?;
            Some(Err(AgentError::NotInFleet {
                agent: *absent,
                run: run.to_string(),
            }))
        }
        _ => None,
    };
    let own = |payload: &bus::Payload| {
        let address = payload.peek::<SetupAddress>().ok()?;
        let addressed = match address {
            SetupAddress::Agent { run: to, id } => &to == run && agents.contains(&id),
            SetupAddress::Plant { run: to } => &to == run,
        };
        if !addressed {
            return None;
        }
        match payload.decode::<Setup>() {
            Ok(setup) => settles(setup),
            Err(error) => {
                tracing::warn!(%error, "dropped an invalid setup");
                None
            }
        }
    };
    match bus.wait_for_payload(&subscriber, SETUP_TIMEOUT, own)? {
        Some(Ok(())) => {}
        Some(Err(error)) => return Err(error),
        None => {
            let agent = agents
                .iter()
                .zip(&setups)
                .find(|(_, setup)| setup.is_none())
                .map_or(first, |(agent, _)| *agent);
            return Err(no_setup(SETUP_TIMEOUT, agent));
        }
    }
    Ok(setups.into_iter().flatten().collect())
}

/// `plan_len`: states in a broadcast (and, at most, inputs in a sequence), to size the ports.
/// The largest ancillary plan this agent can send, with `points` nominal states (to size its
/// answer port).
fn largest_ancillary(setup: &AgentSetup, points: Option<usize>) -> Option<AncillaryPlan> {
    let n = setup.state_dim as usize;
    points.map(|points| AncillaryPlan {
        nominal_states: vec![vec![0.0; n]; points],
        gain: vec![vec![0.0; n]; setup.input_dim as usize],
    })
}

pub(crate) fn open_ports(
    bus: &Bus,
    setup: &AgentSetup,
    (plan_len, broadcast_dim, ancillary_points): (usize, usize, Option<usize>),
) -> Result<(Ports, Vec<Neighbour>), AgentError> {
    let open = |topic: Topic| bus.open_service(&topic, OPEN_TIMEOUT);
    let shard = Shard::of(setup.id);
    let answer_service = open(Topic::AgentToPlant(shard))?;
    let report_service = open(Topic::AgentReport(shard))?;
    let own_trajectory = open(Topic::Trajectory(setup.id))?;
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
        answers: answer_service.publisher(msgs::encoded_len(&AgentToPlant::Done {
            agent: setup.id,
            tick: u64::MAX,
            sent_ns: u64::MAX,
            inputs: vec![vec![0.0; setup.input_dim as usize]; plan_len],
            ancillary: largest_ancillary(setup, ancillary_points),
        }))?,
        reports: report_service.publisher(REPORT_BYTES)?,
        broadcast: own_trajectory.publisher(msgs::encoded_len(&Trajectory {
            sender: setup.id,
            sent_tick: u64::MAX,
            published_ns: u64::MAX,
            state_dim: broadcast_dim as u32,
            states: vec![0.0; plan_len * broadcast_dim],
        }))?,
        _services: {
            services.extend([answer_service, report_service, own_trajectory]);
            services
        },
    };
    Ok((ports, neighbours))
}

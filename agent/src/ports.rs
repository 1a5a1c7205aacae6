//! The agent's ports on the bus: its setup from the coordinator, the services it opens, and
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

pub(crate) struct Ports {
    pub(crate) _services: Vec<ServiceHandle>,
    pub(crate) ticks: Subscriber,
    pub(crate) answers: Publisher,
    pub(crate) reports: Publisher,
    pub(crate) broadcast: Publisher,
    pub(crate) control: Subscriber,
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
    // at once instead of waiting for the timeout. Other agents' parts are not decoded.
    let settles = |setup: Setup| match setup {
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
    let run = bus.run();
    let own = |payload: &bus::Payload| {
        let address = payload.peek::<SetupAddress>().ok()?;
        let addressed = match address {
            SetupAddress::Agent { run: to, id } => &to == run && id == agent,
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
    bus.wait_for_payload(&subscriber, SETUP_TIMEOUT, own)?
        .unwrap_or_else(|| Err(no_setup(SETUP_TIMEOUT)))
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
    let tick_service = open(Topic::PlantTick)?;
    let shard = Shard::of(setup.id);
    let answer_service = open(Topic::AgentToPlant(shard))?;
    let report_service = open(Topic::AgentReport(shard))?;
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

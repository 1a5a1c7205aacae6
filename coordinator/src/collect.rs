//! The coordinator's part of a run: create the services, serve the setups, collect everything
//! the plant and the agents report until the run is over.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::{Duration, Instant};

use bus::{Bus, BusError, FleetSizing, Publisher, ServiceHandle, Shard, Subscriber, Topic};
use msgs::agent_to_coordinator::{AgentReport, AgentTotals, StepDiagnostics, StepReport};
use msgs::coordinator_to_all::{RunControl, Setup};
use msgs::plant_to_coordinator::{PlantEvent, PlantToCoordinator, TickRecord};
use msgs::{IdError, RunId, VesselId};
use scenario::Scenario;

use crate::fault_control::{FaultControl, FaultRecord, ProcessEvent};
use crate::progress;
use crate::results_stream::TrajectoryStream;
use crate::serve;

const POLL: Duration = Duration::from_micros(200);
/// After the plant's end, how long agents get to send their totals.
const AGENT_FINISH_GRACE: Duration = Duration::from_secs(5);

#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Id(#[from] IdError),
    #[error(transparent)]
    Setup(#[from] crate::serve::SetupError),
    #[error("the control port was already released")]
    ControlGone,
}

/// How the plant ended the run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantEnd {
    pub ticks: u64,
    pub completed: bool,
    pub reason: String,
    pub cpu: msgs::clock::CpuTime,
}

/// An agent's totals and the pid it ran as.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentEnd {
    pub pid: u32,
    pub totals: AgentTotals,
}

/// Everything collected during a run.
#[derive(Debug, Default)]
pub struct Collected {
    pub records: Vec<TickRecord>,
    pub steps: Vec<StepReport>,
    /// What only the controllers know of their steps (their kind's own bytes).
    pub diagnostics: Vec<StepDiagnostics>,
    pub agents: BTreeMap<VesselId, AgentEnd>,
    pub plant_end: Option<PlantEnd>,
    /// Messages to the coordinator that did not decode.
    pub dropped_invalid: u64,
    /// Why collection stopped without the plant's end message, if it did.
    pub abort_reason: Option<String>,
    /// What the plant noticed about the agents (down, up) and the scripted faults it reached.
    pub plant_events: Vec<(u64, PlantEvent)>,
    /// Every fault injected, scripted or live.
    pub faults: Vec<FaultRecord>,
    /// Processes that ended or were found dead during the run.
    pub process_events: Vec<ProcessEvent>,
    /// Real time: when each tick was published and its answers arrived.
    pub timings: Vec<msgs::clock::TickTiming>,
    /// From the coordinator's start to the plant's first tick record.
    pub startup: Option<Duration>,
    /// The coordinator's own CPU time, read when collection ended.
    pub coordinator_cpu: msgs::clock::CpuTime,
}

impl Collected {
    /// Ticks the plant ran: its own count, or the ticks it logged when it never said.
    pub fn ticks_run(&self) -> u64 {
        self.plant_end
            .as_ref()
            .map_or(self.records.len() as u64, |end| end.ticks)
    }
}

struct Ports {
    _services: Vec<ServiceHandle>,
    control: Option<(ServiceHandle, Publisher)>,
    setup: Publisher,
    log: Subscriber,
    reports: Subscriber,
}

/// The fleet's vessel ids (the scenario's loader has validated each).
fn vessel_ids(scenario: &Scenario) -> impl Iterator<Item = VesselId> + '_ {
    scenario
        .vessels
        .iter()
        .filter_map(|v| VesselId::new(u64::from(v.id)).ok())
}

fn sizing(scenario: &Scenario) -> FleetSizing {
    // A trajectory service has one subscriber per agent that listens to its sender: on a
    // digraph the out-degree can exceed every in-degree.
    let in_degree = scenario.vessels.iter().map(|v| v.neighbours.len());
    let out_degree = scenario
        .vessels
        .iter()
        .map(|v| scenario.links.iter().filter(|l| l.from == v.id).count());
    let max_degree = in_degree.chain(out_degree).max().unwrap_or(0);
    FleetSizing {
        vessels: scenario.vessels.len(),
        max_degree,
    }
}

fn create_services(
    bus: &Bus,
    scenario: &Scenario,
    setups: &[Setup],
) -> Result<Ports, CollectError> {
    let sizing = sizing(scenario);
    let mut services = Vec::new();
    let shards = Shard::covering(vessel_ids(scenario));
    services.push(bus.create_service(&Topic::PlantTick, sizing)?);
    for shard in &shards {
        services.push(bus.create_service(&Topic::AgentToPlant(*shard), sizing)?);
    }
    for vessel in &scenario.vessels {
        services.push(bus.create_service(
            &Topic::Trajectory(VesselId::new(u64::from(vessel.id))?),
            sizing,
        )?);
    }
    let setup_service = bus.create_service(&Topic::Setup, sizing)?;
    let log_service = bus.create_service(&Topic::PlantLog, sizing)?;
    let report_services = shards
        .iter()
        .map(|shard| bus.create_service(&Topic::AgentReport(*shard), sizing))
        .collect::<Result<Vec<_>, _>>()?;
    let control_service = bus.create_service(&Topic::Control, sizing)?;
    let control_publisher = control_service.publisher(msgs::encoded_len(&RunControl::Collected))?;
    let ports = Ports {
        control: Some((control_service, control_publisher)),
        setup: setup_service.publisher(setups.iter().map(msgs::encoded_len).max().unwrap_or(0))?,
        log: log_service.subscriber()?,
        reports: Subscriber::over(&report_services)?,
        _services: {
            services.extend([setup_service, log_service]);
            services.extend(report_services);
            services
        },
    };
    Ok(ports)
}

/// Every process's setup, in the order the setup service's history delivers them: the agents'
/// first, so that an agent meets its own before the plant's (the fleet's largest, which an
/// agent decodes only if it is not in the fleet).
fn setups(scenario: &Scenario, run: &RunId) -> Result<Vec<Setup>, CollectError> {
    let mut setups: Vec<Setup> = serve::agent_setups(scenario, run)?
        .into_iter()
        .map(|agent| Setup::Agent(Box::new(agent)))
        .collect();
    setups.push(Setup::Plant(serve::plant_setup(scenario, run)?));
    Ok(setups)
}

/// Runs the coordinator's side of the run to its end. Prints the stdout protocol lines;
/// `with_launcher`: `fleet` writes to stdin and applies process faults; `trajectories` gets
/// the ticks as they come (flushed once a period).
pub fn run(
    bus: &Bus,
    scenario: &Scenario,
    (with_launcher, started): (bool, Instant),
    trajectories: &mut TrajectoryStream,
) -> Result<(Collected, Release), CollectError> {
    let setups = setups(scenario, bus.run())?;
    let mut ports = create_services(bus, scenario, &setups)?;
    for setup in &setups {
        ports.setup.send(setup)?;
    }
    let mut faults = FaultControl::new(scenario, with_launcher)?;
    announce(progress::READY);

    let mut collected = Collected::default();
    let mut state = Watch::new(scenario, started);
    let mut next_tick = 0;
    // Every way the watch ends is a reason in the summary; what was collected is kept.
    let ended = loop {
        match watch_once(
            bus,
            scenario,
            &mut ports,
            &mut collected,
            &mut faults,
            &mut state,
            &mut next_tick,
        ) {
            Ok(None) => trajectories.flush_due(&collected.records),
            Ok(Some(reason)) => break reason,
            Err(CollectError::Bus(BusError::Terminated)) => break Some("interrupted".to_string()),
            Err(error) => {
                tracing::error!(%error, "the coordinator stops collecting");
                break Some(format!("aborted: coordinator {error}"));
            }
        }
    };
    if ended.is_some() {
        collected.abort_reason = ended;
    }
    collected.coordinator_cpu = bus::clock::cpu_time();
    collected.faults = std::mem::take(&mut faults.faults);
    collected.process_events = std::mem::take(&mut faults.process_events);
    let completed = collected
        .plant_end
        .as_ref()
        .is_some_and(|end| end.completed);
    announce(&format!("{} {completed}", progress::DONE));
    let (control_service, mut control) = ports.control.take().ok_or(CollectError::ControlGone)?;
    control.send(&RunControl::Collected)?;
    Ok((
        collected,
        Release {
            service: control_service,
            _publisher: control,
        },
    ))
}

/// Keeps the control service (and the `Collected` message in its shared memory) alive until
/// the plant and the agents have read it and gone.
#[derive(Debug)]
pub struct Release {
    service: ServiceHandle,
    _publisher: Publisher,
}

impl Release {
    /// Waits, at most `timeout`, until no process listens for run control any more.
    pub fn wait_for_fleet_exit(self, bus: &Bus, timeout: Duration) -> Result<(), CollectError> {
        let start = Instant::now();
        while self.service.subscriber_count() > 0 && start.elapsed() < timeout {
            bus.wait(Duration::from_millis(5))?;
        }
        Ok(())
    }
}

/// One look at the fleet: drains what arrived, applies due faults, and sleeps a poll.
/// `Some(reason)` ends the run (`Some(None)`: it ended normally).
fn watch_once(
    bus: &Bus,
    scenario: &Scenario,
    ports: &mut Ports,
    collected: &mut Collected,
    faults: &mut FaultControl,
    state: &mut Watch,
    next_tick: &mut u64,
) -> Result<Option<Option<String>>, CollectError> {
    // Delivers the setup history to processes that connected since the last call.
    ports.setup.update_connections()?;
    let news = drain(ports, collected, state.started);
    if news.any {
        state.heard();
    }
    if let Some(tick) = news.latest_tick {
        *next_tick = tick + 1;
        announce(&progress::progress_line(tick + 1, scenario.duration_ticks));
    }
    let control = &mut ports.control.as_mut().ok_or(CollectError::ControlGone)?.1;
    for (index, tick) in news.faults_due {
        faults.fault_due(bus, index, tick, control)?;
    }
    if let Some(reason) = faults.poll(bus, *next_tick, control)? {
        return Ok(Some(Some(reason)));
    }
    let expected = scenario.vessels.len().saturating_sub(faults.dead.len());
    if let Some(reason) = state.should_stop(collected, expected) {
        return Ok(Some(reason));
    }
    bus.wait(POLL)?;
    Ok(None)
}

pub fn announce(line: &str) {
    let mut stdout = std::io::stdout().lock();
    // `fleet` reads these lines; if it is gone there is nobody to tell.
    let _ = writeln!(stdout, "{line}");
    let _ = stdout.flush();
}

struct News {
    latest_tick: Option<u64>,
    any: bool,
    /// Scripted faults the plant has reached: `(index, tick)`.
    faults_due: Vec<(u32, u64)>,
}

fn drain(ports: &Ports, collected: &mut Collected, started: Instant) -> News {
    let mut news = News {
        latest_tick: None,
        any: false,
        faults_due: Vec::new(),
    };
    while let Some(received) = receive_logged::<PlantToCoordinator>(&ports.log) {
        news.any = true;
        match received {
            Ok(PlantToCoordinator::Record(record)) => {
                if collected.records.is_empty() {
                    collected.startup = Some(started.elapsed());
                }
                news.latest_tick = Some(record.tick);
                collected.records.push(record);
            }
            Ok(PlantToCoordinator::Event { tick, event }) => {
                if let PlantEvent::FaultDue { index } = event {
                    news.faults_due.push((index, tick));
                }
                collected.plant_events.push((tick, event));
            }
            Ok(PlantToCoordinator::Finished {
                ticks,
                completed,
                reason,
                cpu,
            }) => {
                collected.plant_end = Some(PlantEnd {
                    ticks,
                    completed,
                    reason,
                    cpu,
                });
            }
            Ok(PlantToCoordinator::Timing(timing)) => collected.timings.push(timing),
            Err(error) => count_invalid(collected, &error),
        }
    }
    while let Some(received) = receive_logged::<AgentReport>(&ports.reports) {
        news.any = true;
        match received {
            Ok(AgentReport::Step(step)) => collected.steps.push(step),
            Ok(AgentReport::Diagnostics(d)) => collected.diagnostics.push(d),
            Ok(AgentReport::Finished { agent, pid, totals }) => {
                collected.agents.insert(agent, AgentEnd { pid, totals });
            }
            Err(error) => count_invalid(collected, &error),
        }
    }
    news
}

/// The next message; a receive failure (a broken connection) is logged and ends this drain.
fn receive_logged<T: serde::de::DeserializeOwned + msgs::Validate>(
    subscriber: &Subscriber,
) -> Option<Result<T, msgs::DecodeError>> {
    match subscriber.receive::<T>() {
        Ok(received) => received,
        Err(error) => {
            tracing::warn!(%error, "receive failed");
            None
        }
    }
}

fn count_invalid(collected: &mut Collected, error: &msgs::DecodeError) {
    collected.dropped_invalid += 1;
    tracing::warn!(%error, "dropped an invalid message");
}

/// Decides when collection is over, and notices a run that has gone silent.
struct Watch {
    /// When the coordinator started (the fleet's start-up is timed from it).
    started: Instant,
    last_heard: Instant,
    silence_limit: Duration,
    plant_end_seen: Option<Instant>,
}

impl Watch {
    fn new(scenario: &Scenario, started: Instant) -> Self {
        let silence_limit = serve::startup_timeout(scenario)
            + Duration::from_millis(3 * scenario.clock.tick_deadline_ms)
            + Duration::from_secs(10);
        Self {
            started,
            last_heard: Instant::now(),
            silence_limit,
            plant_end_seen: None,
        }
    }

    fn heard(&mut self) {
        self.last_heard = Instant::now();
    }

    /// `Some(None)`: the run is over normally; `Some(Some(reason))`: collection gave up.
    /// `fleet_size`: the agents whose process is alive, which all send a final report.
    fn should_stop(&mut self, collected: &Collected, fleet_size: usize) -> Option<Option<String>> {
        if collected.plant_end.is_some() {
            let seen = *self.plant_end_seen.get_or_insert_with(Instant::now);
            if collected.agents.len() >= fleet_size {
                return Some(None);
            }
            if seen.elapsed() > AGENT_FINISH_GRACE {
                let missing = fleet_size - collected.agents.len();
                return Some(Some(format!("{missing} agents sent no final report")));
            }
            return None;
        }
        if self.last_heard.elapsed() > self.silence_limit {
            return Some(Some(format!(
                "nothing heard from the fleet for {:?}",
                self.silence_limit
            )));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::coordinator_to_all::SetupAddress;

    /// A process decodes only the setup whose address is its own, and an agent meets its own
    /// before the plant's: the order and the addresses must hold for every setup.
    #[test]
    fn setups_come_agents_first_and_each_peeks_as_its_own_address() {
        let scenario = scenario::load_str(
            crate::test_fleet::THREE_VESSELS,
            std::path::Path::new("three.toml"),
            None,
            &crate::test_fleet::REGISTRY,
        )
        .expect("a valid scenario");
        let run = RunId::new("peek").expect("valid");
        let setups = setups(&scenario, &run).expect("setups");
        assert_eq!(setups.len(), scenario.vessels.len() + 1);
        assert!(matches!(setups.last(), Some(Setup::Plant(_))));
        for setup in &setups {
            let address: SetupAddress = msgs::peek(&msgs::encode(setup)).expect("peeks");
            let expected = match setup {
                Setup::Plant(plant) => SetupAddress::Plant {
                    run: plant.run.clone(),
                },
                Setup::Agent(agent) => SetupAddress::Agent {
                    run: agent.run.clone(),
                    id: agent.id,
                },
            };
            assert_eq!(address, expected);
        }
    }
}

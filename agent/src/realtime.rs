//! The agent process's loop in real time (docs/REALTIME.md).
//!
//! The agent runs on its own timer ([`OwnClock`]: offset, drift, jitter). At each own instant it
//! takes the newest plant tick it has (older ones are dropped), hands its controller the
//! neighbours' trajectories whose wall-clock delivery time has passed ([`WallLine`]), and, if
//! its schedule says so, computes, broadcasts, answers the plant with
//! `Done { tick: <the measured tick> }` and reports; between a self-triggered agent's instants
//! it answers with an empty sequence (it holds its plan; the plant then knows it is not late).
//! The schedule counts own instants, so `hold_ticks` is in periods of the agent's own clock.
//!
//! An instant needs a measurement newer than the last one used: if none has come, the agent
//! waits for it until its next instant (then that instant is skipped), so a clock running
//! fast, or in phase with the plant, never computes twice on one measurement. Instants that
//! passed while the agent was computing are skipped too, as a periodic timer that overran.

use std::time::{Duration, Instant};

use bus::Bus;
use msgs::agent_to_coordinator::AgentTotals;
use msgs::agent_to_plant::AgentToPlant;
use msgs::coordinator_to_all::AgentSetup;

use crate::inbox::link_rng;
use crate::own_clock::OwnClock;
use crate::runtime::{
    drain_valid, finish, prepare, Agent, AgentError, Ports, Start, READY_REPEAT, STARTUP_POLL,
};
use crate::tick::{MeasuredTick, TickMessage};
use crate::wall_inbox::WallLine;

/// What a wait ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Heard {
    /// The wait's deadline (or, if asked for, a new measurement) came.
    Continue,
    /// The plant has finished the run.
    Finished,
}

/// The real-time state around the shared [`Agent`].
struct Realtime {
    /// The newest plant tick received, and whether it has been used at an instant.
    newest: Option<MeasuredTick>,
    last_used: Option<u64>,
    last_tick_at: Instant,
    silence_limit: Duration,
    /// One per neighbour, in the order of `Agent::neighbours`.
    lines: Vec<WallLine>,
    /// Instants skipped for want of a new measurement, and instants lost to an overrun.
    stale_instants: u64,
    overrun_instants: u64,
}

/// Runs the agent in real time until the plant says the run is over.
pub fn run(
    bus: &Bus,
    setup: AgentSetup,
    start: Start,
    kinds: &kind::Registry,
) -> Result<AgentTotals, AgentError> {
    let (mut agent, mut ports) = prepare(bus, setup, start, kinds)?;
    let period =
        Duration::from_secs_f64(agent.setup.sampling_period_s / agent.setup.clock.clock.time_scale);
    let silence_limit = Duration::from_millis(3 * agent.setup.tick_deadline_ms + 10_000);
    let Some(first) = wait_for_first_tick(bus, &mut ports, &mut agent, silence_limit)? else {
        return finish(bus, &mut ports, agent);
    };
    let (mut clock, mut rt) = Realtime::start(&agent, first, period, silence_limit);
    let mut instant = 0;
    loop {
        let due = clock.instant(instant);
        if rt.listen(bus, &mut ports, &mut agent, (due, false))? == Heard::Finished {
            break;
        }
        // No new measurement yet: wait for it, but not beyond the next instant.
        if rt.newest_unused().is_none() {
            let next = clock.instant(instant + 1);
            if rt.listen(bus, &mut ports, &mut agent, (next, true))? == Heard::Finished {
                break;
            }
        }
        if rt.newest_unused().is_some() {
            rt.act(&mut ports, &mut agent, instant)?;
        } else {
            rt.stale_instants += 1;
        }
        instant += 1;
        while clock.instant(instant + 1) <= Instant::now() {
            instant += 1;
            rt.overrun_instants += 1;
        }
    }
    tracing::info!(
        instants = instant,
        stale = rt.stale_instants,
        overrun = rt.overrun_instants,
        "real-time loop finished"
    );
    finish(bus, &mut ports, agent)
}

/// Longest single wait, so that a silent plant is noticed.
const SILENCE_CHECK: Duration = Duration::from_millis(100);

impl Realtime {
    /// The agent's own clock and loop state, from the first tick it received.
    fn start(
        agent: &Agent,
        first: MeasuredTick,
        period: Duration,
        silence_limit: Duration,
    ) -> (OwnClock, Self) {
        // The plant's tick `k` is at its start + k T / S, and says when that is on the host's
        // clock: the agent's clock starts there (not at the first tick's arrival, which in a
        // large fleet's first wake-up differs by tens of milliseconds from agent to agent).
        let arrived = Instant::now();
        let instant = bus::clock::instant_of(first.instant_ns);
        let start = instant
            .checked_sub(period.mul_f64(first.tick as f64))
            .unwrap_or(instant);
        let setup = &agent.setup;
        let clock = OwnClock::new(
            &setup.clock,
            (setup.seed, setup.id),
            setup.sampling_period_s,
            start,
        );
        let lines = setup
            .neighbours
            .iter()
            .map(|n| WallLine::new(n.delay, link_rng(setup.seed, n.id, setup.id), period))
            .collect();
        let realtime = Self {
            newest: Some(first),
            last_used: None,
            last_tick_at: arrived,
            silence_limit,
            lines,
            stale_instants: 0,
            overrun_instants: 0,
        };
        (clock, realtime)
    }

    /// The newest tick, if it is newer than the one used last.
    fn newest_unused(&self) -> Option<&MeasuredTick> {
        self.newest
            .as_ref()
            .filter(|tick| self.last_used.is_none_or(|used| tick.tick > used))
    }

    /// Receives ticks (keeping the newest) and control until `deadline`, or until a new
    /// measurement has come if `stop_on_new`.
    fn listen(
        &mut self,
        bus: &Bus,
        ports: &mut Ports,
        agent: &mut Agent,
        (deadline, stop_on_new): (Instant, bool),
    ) -> Result<Heard, AgentError> {
        loop {
            while let Some(message) = agent.receive_tick(ports)? {
                match message {
                    TickMessage::Finished => return Ok(Heard::Finished),
                    TickMessage::Aborted => return Err(AgentError::Aborted),
                    TickMessage::Running(tick) => {
                        self.last_tick_at = Instant::now();
                        self.newest = Some(tick);
                    }
                }
            }
            agent.read_control(ports)?;
            if stop_on_new && self.newest_unused().is_some() {
                return Ok(Heard::Continue);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(Heard::Continue);
            }
            if self.last_tick_at.elapsed() > self.silence_limit {
                return Err(AgentError::PlantSilent(self.silence_limit));
            }
            // A tick wakes the agent at once. Trajectories need no wake-up: each carries its
            // publication instant, and they are read at the instant that uses them.
            bus.wait_for_message_until(&ports.ticks, deadline.min(now + SILENCE_CHECK))?;
        }
    }

    /// Moves what arrived from each neighbour into its wall-clock line, delayed from the
    /// instant its sender published it.
    fn drain_neighbours(&mut self, agent: &mut Agent) -> Result<(), AgentError> {
        let state_dim = agent.broadcast_state_dim();
        for (neighbour, line) in agent.neighbours.iter().zip(&mut self.lines) {
            drain_valid(
                (&neighbour.subscriber, neighbour.id, state_dim),
                &mut agent.totals,
                |trajectory| line.push(trajectory, bus::clock::instant_of(trajectory.published_ns)),
            )?;
        }
        Ok(())
    }

    /// Own instant `instant`, with the newest measurement: deliver what is due, then compute
    /// (or hold) as the schedule says.
    fn act(
        &mut self,
        ports: &mut Ports,
        agent: &mut Agent,
        instant: u64,
    ) -> Result<(), AgentError> {
        self.drain_neighbours(agent)?;
        let Some(tick) = self.newest.as_ref() else {
            return Ok(());
        };
        self.last_used = Some(tick.tick);
        agent.rejoin_at(tick);
        agent.release_held(ports, tick.tick)?;
        let now = Instant::now();
        for (neighbour, line) in agent.neighbours.iter_mut().zip(&mut self.lines) {
            let neighbour_line = &mut neighbour.line;
            agent.totals.trajectories_delivered +=
                line.deliver_due(now, |message| neighbour_line.deliver(message));
        }
        let Some(state) = agent.own_state(tick) else {
            return Ok(());
        };
        let due = agent.schedule.is_due(instant);
        if let Some(hold_instants) = agent.act(ports, tick.tick, state, due)? {
            agent.schedule.computed(instant, hold_instants);
        }
        Ok(())
    }
}

/// Says `Ready` until the plant's first tick; returns the newest tick by then (`None`: the
/// plant finished before ticking).
fn wait_for_first_tick(
    bus: &Bus,
    ports: &mut Ports,
    agent: &mut Agent,
    silence_limit: Duration,
) -> Result<Option<MeasuredTick>, AgentError> {
    // Before the first tick the plant waits for the whole fleet to be ready.
    let startup_limit = Duration::from_millis(agent.setup.startup_timeout_ms) + silence_limit;
    let started = Instant::now();
    let mut last_ready = Instant::now();
    let mut newest = None;
    loop {
        while let Some(message) = agent.receive_tick(ports)? {
            match message {
                TickMessage::Finished => return Ok(None),
                TickMessage::Aborted => return Err(AgentError::Aborted),
                TickMessage::Running(tick) => newest = Some(tick),
            }
        }
        if newest.is_some() {
            return Ok(newest);
        }
        if started.elapsed() > startup_limit {
            return Err(AgentError::PlantSilent(startup_limit));
        }
        // The answer service keeps no history: say `Ready` again now and then.
        if last_ready.elapsed() > READY_REPEAT {
            ports.answers.send(&AgentToPlant::Ready {
                agent: agent.setup.id,
            })?;
            agent.connect(ports)?;
            last_ready = Instant::now();
        }
        bus.wait_for_message(&ports.ticks, STARTUP_POLL)?;
    }
}

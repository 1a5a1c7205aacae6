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
//!
//! The agents of a process (`group::Group`) share one loop: it waits for the earliest of their
//! instants (or a new tick), then moves every agent whose instant has come, in the group's
//! order.

use std::time::{Duration, Instant};

use bus::Bus;
use msgs::agent_to_coordinator::AgentTotals;
use msgs::coordinator_to_all::AgentSetup;

use crate::group::{Group, Member, Phase};
use crate::inbox::link_rng;
use crate::lockstep::{READY_REPEAT, STARTUP_POLL};
use crate::own_clock::OwnClock;
use crate::runtime::{drain_valid, Agent, AgentError, Ports, Start};
use crate::tick::MeasuredTick;
use crate::wall_inbox::WallLine;

/// Longest single wait, so that a silent plant is noticed.
const SILENCE_CHECK: Duration = Duration::from_millis(100);

/// What an agent waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Waiting {
    /// Its instant `instant`.
    Instant,
    /// A measurement newer than the last one used, until its next instant (then the instant
    /// is skipped).
    Measurement,
}

/// One agent's real-time state beside its [`Agent`].
struct Realtime {
    clock: OwnClock,
    /// The own instant the agent is at, and what it waits for there until `until`.
    instant: u64,
    waiting: Waiting,
    until: Instant,
    /// The newest plant tick received, and whether it has been used at an instant.
    newest: Option<MeasuredTick>,
    last_used: Option<u64>,
    /// One per neighbour, in the order of `Agent::neighbours`.
    lines: Vec<WallLine>,
    /// Instants skipped for want of a new measurement, and instants lost to an overrun.
    stale_instants: u64,
    overrun_instants: u64,
}

/// Runs the agents of `setups` in real time until the plant says the run is over.
pub fn run(
    bus: &Bus,
    setups: Vec<AgentSetup>,
    start: Start,
    kinds: &kind::Registry,
) -> Result<Vec<AgentTotals>, AgentError> {
    let mut group = Group::prepare(bus, setups, start, kinds)?;
    let silence_limit = group.silence_limit();
    let Some(firsts) = wait_for_first_tick(bus, &mut group)? else {
        return group.finish(bus);
    };
    let mut states: Vec<Realtime> = group
        .members
        .iter()
        .zip(firsts)
        .map(|(member, first)| Realtime::start(&member.agent, first))
        .collect();
    let mut last_tick_at = Instant::now();
    'run: loop {
        let until = states
            .iter()
            .map(|s| s.until)
            .min()
            .unwrap_or_else(Instant::now);
        match listen(bus, &mut group, &mut states, until)? {
            Some(Phase::Finished) => break,
            Some(_) => last_tick_at = Instant::now(),
            None => {}
        }
        if last_tick_at.elapsed() > silence_limit {
            return Err(AgentError::PlantSilent(silence_limit));
        }
        for index in 0..states.len() {
            // The group's earlier agents may have stepped through a tick or more: each acts on
            // the newest measurement there is when its turn comes, as it would alone.
            match take_ticks(&mut group, &mut states)? {
                Some(Phase::Finished) => break 'run,
                Some(_) => last_tick_at = Instant::now(),
                None => {}
            }
            states[index].advance(&mut group.members[index])?;
        }
    }
    for (member, state) in group.members.iter().zip(&states) {
        tracing::info!(
            agent = %member.agent.setup.id,
            instants = state.instant,
            stale = state.stale_instants,
            overrun = state.overrun_instants,
            "real-time loop finished"
        );
    }
    group.finish(bus)
}

/// Receives ticks (each agent keeps the newest) and control until `until`, or until a tick
/// has come (`Some(Running)`), or the run is over.
fn listen(
    bus: &Bus,
    group: &mut Group,
    states: &mut [Realtime],
    until: Instant,
) -> Result<Option<Phase>, AgentError> {
    loop {
        let heard = take_ticks(group, states)?;
        if heard == Some(Phase::Finished) {
            return Ok(heard);
        }
        group.read_control()?;
        let now = Instant::now();
        if heard.is_some() || now >= until {
            return Ok(heard);
        }
        // A tick wakes the process at once. Trajectories need no wake-up: each carries its
        // publication instant, and they are read at the instant that uses them.
        bus.wait_for_message_until(&group.inputs.ticks, until.min(now + SILENCE_CHECK))?;
    }
}

/// Receives the ticks waiting (each agent keeps the newest): `Some(Running)` if one came,
/// `Some(Finished)` if the run is over.
fn take_ticks(group: &mut Group, states: &mut [Realtime]) -> Result<Option<Phase>, AgentError> {
    let mut heard = None;
    let mut keep_newest = |index: usize, _: &mut Agent, tick| states[index].newest = Some(tick);
    while let Some(phase) = group.receive_tick(&mut keep_newest)? {
        match phase {
            Phase::Finished => return Ok(Some(Phase::Finished)),
            Phase::Aborted => return Err(AgentError::Aborted),
            Phase::Running => heard = Some(Phase::Running),
        }
    }
    Ok(heard)
}

impl Realtime {
    /// The agent's own clock and loop state, from the first tick it received.
    fn start(agent: &Agent, first: Option<MeasuredTick>) -> Self {
        let setup = &agent.setup;
        let period =
            Duration::from_secs_f64(setup.sampling_period_s / setup.clock.clock.time_scale);
        // The plant's tick `k` is at its start + k T / S, and says when that is on the host's
        // clock: the agent's clock starts there (not at the first tick's arrival, which in a
        // large fleet's first wake-up differs by tens of milliseconds from agent to agent).
        let start = first.as_ref().map_or_else(Instant::now, |first| {
            let instant = bus::clock::instant_of(first.instant_ns);
            instant
                .checked_sub(period.mul_f64(first.tick as f64))
                .unwrap_or(instant)
        });
        let mut clock = OwnClock::new(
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
        Self {
            until: clock.instant(0),
            clock,
            instant: 0,
            waiting: Waiting::Instant,
            newest: first,
            last_used: None,
            lines,
            stale_instants: 0,
            overrun_instants: 0,
        }
    }

    /// The newest tick, if it is newer than the one used last.
    fn newest_unused(&self) -> Option<&MeasuredTick> {
        self.newest
            .as_ref()
            .filter(|tick| self.last_used.is_none_or(|used| tick.tick > used))
    }

    /// Moves the agent on as far as the time and its measurements allow: at its instant it
    /// acts on a new measurement, or waits for one until its next instant.
    fn advance(&mut self, member: &mut Member) -> Result<(), AgentError> {
        let now = Instant::now();
        if self.waiting == Waiting::Instant {
            if now < self.until {
                return Ok(());
            }
            if self.newest_unused().is_none() {
                // No new measurement yet: wait for it, but not beyond the next instant.
                self.waiting = Waiting::Measurement;
                self.until = self.clock.instant(self.instant + 1);
                return Ok(());
            }
        }
        if self.newest_unused().is_some() {
            self.act(&mut member.ports, &mut member.agent)?;
        } else if now >= self.until {
            self.stale_instants += 1;
        } else {
            return Ok(());
        }
        self.next_instant();
        Ok(())
    }

    /// The next own instant; those that passed while the agent computed are lost, as a
    /// periodic timer's that overran.
    fn next_instant(&mut self) {
        self.instant += 1;
        let now = Instant::now();
        while self.clock.instant(self.instant + 1) <= now {
            self.instant += 1;
            self.overrun_instants += 1;
        }
        self.waiting = Waiting::Instant;
        self.until = self.clock.instant(self.instant);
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
    fn act(&mut self, ports: &mut Ports, agent: &mut Agent) -> Result<(), AgentError> {
        let instant = self.instant;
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
                line.deliver_due((now, tick.tick), |message| neighbour_line.deliver(message));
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

/// Says `Ready` until the plant's first tick; returns each member's part of the newest tick
/// by then (`None`: the plant finished before ticking).
fn wait_for_first_tick(
    bus: &Bus,
    group: &mut Group,
) -> Result<Option<Vec<Option<MeasuredTick>>>, AgentError> {
    // Before the first tick the plant waits for the whole fleet to be ready.
    let startup_limit = group.startup_limit();
    let started = Instant::now();
    let mut last_ready = Instant::now();
    let mut firsts: Vec<Option<MeasuredTick>> = group.members.iter().map(|_| None).collect();
    let mut ticked = false;
    loop {
        let mut keep_newest = |index: usize, _: &mut Agent, tick| firsts[index] = Some(tick);
        while let Some(phase) = group.receive_tick(&mut keep_newest)? {
            match phase {
                Phase::Finished => return Ok(None),
                Phase::Aborted => return Err(AgentError::Aborted),
                Phase::Running => ticked = true,
            }
        }
        if ticked {
            return Ok(Some(firsts));
        }
        if started.elapsed() > startup_limit {
            return Err(AgentError::PlantSilent(startup_limit));
        }
        // The answer service keeps no history: say `Ready` again now and then.
        if last_ready.elapsed() > READY_REPEAT {
            group.say_ready()?;
            last_ready = Instant::now();
        }
        bus.wait_for_message(&group.inputs.ticks, STARTUP_POLL)?;
    }
}

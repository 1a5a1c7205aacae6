//! An agent process's loop in lockstep: every tick of the plant, every agent of the process
//! (`group::Group`) steps in turn.

use std::time::{Duration, Instant};

use bus::Bus;
use msgs::agent_to_coordinator::AgentTotals;
use msgs::coordinator_to_all::AgentSetup;

use kind::Registry;

use crate::group::{Group, Phase};
use crate::runtime::{AgentError, Start};
use crate::tick::MeasuredTick;

/// Longest wait for the plant's tick between looks at the control topic (an `Abort` when the
/// plant is gone) and at the silence limit; a tick wakes the process at once (the tick topic
/// has a paired event service), and each tick the process reads control first anyway. A
/// wake-up without a tick costs the fleet's cores: at 10 ms, a thousand agents waiting out
/// ticks of 150-250 ms woke about 100 000 times a second between them (HISTORY.md 3.5).
const POLL: Duration = Duration::from_millis(200);
/// Longest wait before the first tick, while the rest of the fleet starts. The first tick
/// wakes the process at once; this only paces the `Ready` repeats and the control checks. It
/// was 2 ms: a thousand ready agents waking 500 times a second each took the cores from those
/// still starting (HISTORY.md "From 3.2").
pub(crate) const STARTUP_POLL: Duration = Duration::from_millis(50);
/// How often a process repeats its agents' `Ready` until the plant starts ticking.
pub(crate) const READY_REPEAT: Duration = Duration::from_millis(100);

/// Runs the agents of `setups` until the plant says the run is over.
pub fn run(
    bus: &Bus,
    setups: Vec<AgentSetup>,
    start: Start,
    kinds: &Registry,
) -> Result<Vec<AgentTotals>, AgentError> {
    let mut group = Group::prepare(bus, setups, start, kinds)?;
    tick_loop(bus, &mut group)?;
    group.finish(bus)
}

/// Every tick until the plant says the run is over (or it, or the coordinator, is gone).
fn tick_loop(bus: &Bus, group: &mut Group) -> Result<(), AgentError> {
    let silence_limit = group.silence_limit();
    let startup_limit = group.startup_limit();
    let mut pending: Vec<Option<MeasuredTick>> = group.members.iter().map(|_| None).collect();
    let mut last_tick = Instant::now();
    let mut last_ready = Instant::now();
    let mut ticking = false;
    loop {
        // Until the first tick shows that the plant heard us, say `Ready` again now and then.
        if !ticking && last_ready.elapsed() > READY_REPEAT {
            group.say_ready()?;
            last_ready = Instant::now();
        }
        group.read_control()?;
        if latest_ticks(group, &mut pending)? == Some(Phase::Finished) {
            return Ok(());
        }
        // Straight to the wait after a tick: a tick that came meanwhile has left its wake-up
        // there, so the wait returns at once, and looking for one first would cost two
        // receives on empty queues a tick.
        if pending.iter().any(Option::is_some) {
            ticking = true;
            last_tick = Instant::now();
            for (member, tick) in group.members.iter_mut().zip(&mut pending) {
                if let Some(tick) = tick.take() {
                    member.agent.on_tick(&mut member.ports, &tick)?;
                    member.agent.spare_state = tick.own_state;
                }
            }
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
        // A dead plant is not looked for here: listing iceoryx2's nodes costs as much as the
        // fleet is large, and every agent doing it made a large fleet's ticks quadratic
        // (HISTORY.md "From 3.2"). The coordinator watches the nodes and sends `Abort`; the plant
        // watches the coordinator and sends `Aborted`.
        // Agents still starting need the cores: wait politely until the plant ticks.
        let poll = if ticking { POLL } else { STARTUP_POLL };
        bus.wait_for_message(&group.inputs.ticks, poll)?;
    }
}

/// Drains the tick queue into `pending`: after a stall several ticks wait, and only the newest
/// matters (the plant has moved on; answering old ticks would only keep the agent behind).
fn latest_ticks(
    group: &mut Group,
    pending: &mut [Option<MeasuredTick>],
) -> Result<Option<Phase>, AgentError> {
    let mut phase = None;
    let mut keep_newest = |index: usize, agent: &mut crate::runtime::Agent, tick| {
        let slot: &mut Option<MeasuredTick> = &mut pending[index];
        if slot.is_some() {
            agent.totals.ticks_skipped += 1;
        }
        *slot = Some(tick);
    };
    while let Some(received) = group.receive_tick(&mut keep_newest)? {
        match received {
            Phase::Running => phase = Some(Phase::Running),
            Phase::Finished => return Ok(Some(Phase::Finished)),
            Phase::Aborted => return Err(AgentError::Aborted),
        }
    }
    Ok(phase)
}

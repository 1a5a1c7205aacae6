//! Which agents share a process (`[processes] agents_per_process`, `fleet run --group k`).
//!
//! The fleet's vessels, in id order, are cut into groups of `agents_per_process` (the last may
//! be smaller); each group is one agent process. The launcher starts them by these names, and
//! the coordinator knows by them which agents a process that ended took with it.

use crate::types::Scenario;

/// One agent process of a fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentProcess {
    /// Its name on the bus, in `fleet ps` and in the logs: `agent-ID` for a process of one
    /// agent, `agents-FIRST-LAST` (the group's first and last vessel ids) for a group.
    pub name: String,
    /// Its vessels' ids, in id order.
    pub agents: Vec<u16>,
}

impl AgentProcess {
    fn of(agents: Vec<u16>) -> Self {
        let name = match agents.as_slice() {
            [one] => format!("agent-{one}"),
            [first, .., last] => format!("agents-{first}-{last}"),
            [] => String::new(),
        };
        Self { name, agents }
    }
}

impl Scenario {
    /// The fleet's agent processes, in the order of their vessels' ids.
    pub fn agent_processes(&self) -> Vec<AgentProcess> {
        let ids: Vec<u16> = self.vessels.iter().map(|v| v.id).collect();
        ids.chunks(self.agents_per_process.max(1))
            .map(|chunk| AgentProcess::of(chunk.to_vec()))
            .collect()
    }
}

/// The agents a fault on `agent` acts on: a process fault (kill, stall, resume, restart) every
/// agent of `agent`'s process, a link fault `agent` alone.
pub fn agents_a_fault_takes(processes: &[AgentProcess], agent: u16, link_fault: bool) -> Vec<u16> {
    let process = processes.iter().find(|p| p.agents.contains(&agent));
    match process {
        Some(process) if !link_fault => process.agents.clone(),
        _ => vec![agent],
    }
}

//! Children that end during a run: an agent's end is reported to the coordinator and the fleet
//! goes on; the plant's or the coordinator's abnormal end is the run's failure.

use coordinator::progress::FromLauncher;

use crate::children;
use crate::run::Fleet;

impl Fleet {
    /// Children that ended since the last look. An agent's end is reported to the coordinator
    /// (and on stderr); the plant's or the coordinator's abnormal end is the run's failure.
    pub(crate) async fn check_children(
        &mut self,
        coordinator_done: bool,
    ) -> anyhow::Result<Option<String>> {
        let mut ended = Vec::new();
        for (index, child) in self.children.iter_mut().enumerate() {
            if child.ended {
                continue;
            }
            if let Some(status) = child.child.try_wait()? {
                child.ended = true;
                ended.push((index, status));
            }
        }
        for (index, status) in ended {
            let child = &self.children[index];
            let agents = self.agent_process(&child.name).map(|p| p.agents.clone());
            let how = children::describe(status);
            let abnormal =
                status.code().is_none() || (child.name != "coordinator" && !status.success());
            let Some(agents) = agents else {
                if abnormal && !(coordinator_done && status.code().is_none()) {
                    let lost = if child.name == "coordinator" {
                        "; summary.json is fleet's (how far the run got, why it ended), \
                         trajectories.csv holds the ticks up to its last flush (once a second)"
                    } else {
                        ""
                    };
                    self.end_reason = Some(format!("aborted: {} {how}", child.name));
                    let failure = format!(
                        "process {} (pid {}) {how}{lost}\n{}",
                        child.name,
                        child.pid,
                        children::log_tail(child, 20)
                    );
                    // A dead plant: the coordinator looks for its dead node at once, and tells
                    // the agents the run is aborted (its periodic look is seconds apart when
                    // `fleet` supervises).
                    if child.name != "coordinator" {
                        let message = FromLauncher::Exited {
                            process: child.name.clone(),
                            status: children::exit_of(status),
                        };
                        self.tell_coordinator(&message).await;
                    }
                    return Ok(Some(failure));
                }
                continue;
            };
            if abnormal && !coordinator_done {
                errln!(
                    "{} (pid {}) {how}{}; the fleet goes on without it",
                    child.name,
                    child.pid,
                    crate::supervise::taking(&agents)
                );
            }
            let message = FromLauncher::Exited {
                process: child.name.clone(),
                status: children::exit_of(status),
            };
            self.tell_coordinator(&message).await;
        }
        Ok(None)
    }

    /// Before a restart: the old process of `name`, if it ended and nobody said so yet, is
    /// reported now, so that the coordinator learns of its end before of its successor.
    pub(crate) async fn report_ended_agent(&mut self, name: &str) -> anyhow::Result<()> {
        let Some(child) = self.children.iter_mut().rev().find(|c| c.name == name) else {
            return Ok(());
        };
        if child.ended {
            return Ok(());
        }
        let Some(status) = child.child.try_wait()? else {
            return Ok(());
        };
        child.ended = true;
        let exit = children::exit_of(status);
        if !exit.is_clean() {
            errln!(
                "{name} (pid {}) {exit}; the fleet goes on without it",
                child.pid
            );
        }
        let message = FromLauncher::Exited {
            process: name.to_string(),
            status: exit,
        };
        self.tell_coordinator(&message).await;
        Ok(())
    }
}

//! What the supervisor of a run does to its own processes: the scripted faults the plant
//! pauses for, and the live requests of `fleet kill|stall|resume|restart|delay|drop`.

use std::time::Duration;

use anyhow::{bail, Context};
use coordinator::progress::{FromLauncher, LiveFault};
use msgs::faults::LinkFault;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use scenario::FaultSpec;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};

use crate::children;
use crate::live::{self, LiveReply, LiveRequest};
use crate::run::{Fleet, ResumeAt, StallClock};

/// How long a killed process may take to be reaped.
const KILL_WAIT: Duration = Duration::from_secs(5);

/// The supervisor's socket for live requests.
pub fn listen(fleet_pid: u32) -> anyhow::Result<UnixListener> {
    let path = live::socket_path(fleet_pid);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // A socket left by an earlier `fleet` of the same pid (killed with SIGKILL) is stale.
    let _ = std::fs::remove_file(&path);
    UnixListener::bind(&path).with_context(|| format!("listening on {}", path.display()))
}

impl Fleet {
    /// Scripted fault `index` (the plant waits for it): applied, then confirmed.
    pub(crate) async fn apply_scripted(&mut self, index: u32) {
        let Some(fault) = self.faults.iter().find(|f| f.index == index).copied() else {
            return;
        };
        let process = self.process_named(&fault.agent.to_string());
        let result = match fault.kind {
            FaultSpec::Kill => self.kill(&process).await,
            FaultSpec::Stall { for_s } => {
                let until = match self.stall_clock {
                    StallClock::Wall { time_scale } => ResumeAt::Wall(
                        tokio::time::Instant::now() + Duration::from_secs_f64(for_s / time_scale),
                    ),
                    StallClock::Ticks { sampling_period_s } => {
                        let ticks = (for_s / sampling_period_s - 1e-9).ceil().max(1.0) as u64;
                        ResumeAt::Tick(fault.tick + ticks)
                    }
                };
                self.stall(&process, Some(until))
            }
            FaultSpec::Restart => match self.report_ended_agent(&process).await {
                Ok(()) => self.restart(&process),
                Err(error) => Err(error),
            },
            // Link faults never reach `fleet`: the coordinator hands them to the agent.
            FaultSpec::Delay { .. } | FaultSpec::Drop { .. } => Ok(String::new()),
        };
        if let Err(error) = result {
            errln!("warning: scripted fault {index} on {process}: {error:#}");
        }
        self.tell_coordinator(&FromLauncher::Applied { index })
            .await;
    }

    /// One live request from the socket: applied, recorded by the coordinator, answered.
    pub(crate) async fn serve_request(&mut self, stream: UnixStream) {
        let (read, mut write) = stream.into_split();
        let mut line = String::new();
        let mut reader = BufReader::new(read);
        let read_line = reader.read_line(&mut line);
        let reply = match tokio::time::timeout(Duration::from_secs(5), read_line).await {
            Ok(Ok(_)) => match serde_json::from_str::<LiveRequest>(line.trim()) {
                Ok(request) => self.live(&request).await,
                Err(error) => Err(anyhow::anyhow!("unreadable request: {error}")),
            },
            _ => Err(anyhow::anyhow!("no request")),
        };
        let reply = match reply {
            Ok(message) => LiveReply { ok: true, message },
            Err(error) => LiveReply {
                ok: false,
                message: format!("{error:#}"),
            },
        };
        let text = serde_json::to_string(&reply).unwrap_or_default() + "\n";
        // A client that left does not need the answer.
        let _ = write.write_all(text.as_bytes()).await;
    }

    async fn live(&mut self, request: &LiveRequest) -> anyhow::Result<String> {
        let process = self.process_named(request.process());
        // The agent the request named, or the first of the process it named: the coordinator
        // takes a process fault to every agent of the agent's process.
        let named = live::process_name(request.process());
        let agent = named
            .strip_prefix("agent-")
            .and_then(|id| id.parse::<u16>().ok());
        let first = self
            .agent_process(&process)
            .and_then(|p| p.agents.first().copied());
        let link_fault = matches!(
            request,
            LiveRequest::Delay { .. } | LiveRequest::Drop { .. }
        );
        if link_fault && agent.is_none() && first.is_some() {
            bail!("link faults are for one agent's links: name an agent of {process}, not the process");
        }
        let agent = agent.or(first);
        let (message, fault) = match request {
            LiveRequest::Kill { .. } => (self.kill(&process).await?, LiveFault::Kill),
            LiveRequest::Stall { .. } => (self.stall(&process, None)?, LiveFault::Stall),
            LiveRequest::Resume { .. } => (self.resume(&process)?, LiveFault::Resume),
            LiveRequest::Restart { .. } => {
                // The coordinator first removes the old process's dead node, so that it is
                // never taken for the new one.
                let agent = self.restartable(&process)?;
                self.report_ended_agent(&process).await?;
                let fault = LiveFault::Restart;
                self.tell_coordinator(&FromLauncher::Live { agent, fault })
                    .await;
                return self.restart(&process);
            }
            LiveRequest::Delay {
                extra_ticks,
                for_ticks,
                ..
            } => (
                format!(
                    "{process}: outgoing messages {extra_ticks} ticks late for {for_ticks} ticks"
                ),
                LiveFault::Link {
                    fault: LinkFault::Delay {
                        extra_ticks: *extra_ticks,
                    },
                    for_ticks: *for_ticks,
                },
            ),
            LiveRequest::Drop {
                fraction,
                for_ticks,
                ..
            } => {
                if !(0.0..=1.0).contains(fraction) {
                    bail!("a drop fraction is in [0, 1], not {fraction}");
                }
                (
                    format!(
                        "{process}: {fraction} of outgoing messages dropped for {for_ticks} ticks"
                    ),
                    LiveFault::Link {
                        fault: LinkFault::Drop {
                            fraction: *fraction,
                        },
                        for_ticks: *for_ticks,
                    },
                )
            }
        };
        match agent {
            Some(agent) => {
                self.tell_coordinator(&FromLauncher::Live { agent, fault })
                    .await
            }
            None if matches!(fault, LiveFault::Link { .. }) => {
                bail!("link faults are for agents, not {process}")
            }
            None => {}
        }
        Ok(message)
    }

    /// The running process called `name` (the newest one of that name).
    fn running(&mut self, name: &str) -> anyhow::Result<&mut children::FleetChild> {
        let known: Vec<String> = self.children.iter().map(|c| c.name.clone()).collect();
        let Some(child) = self.children.iter_mut().rev().find(|c| c.name == name) else {
            bail!(
                "the run has no process {name:?}; it has {}",
                known.join(", ")
            );
        };
        if child.ended || child.child.try_wait()?.is_some() {
            bail!("{name} (pid {}) has already exited", child.pid);
        }
        Ok(child)
    }

    /// SIGKILL, and wait until the process is gone (so the fault has happened when we say so).
    async fn kill(&mut self, name: &str) -> anyhow::Result<String> {
        let agents = self.agents_taken(name);
        let child = self.running(name)?;
        signal(child.pid, Signal::SIGKILL)?;
        let pid = child.pid;
        let status = tokio::time::timeout(KILL_WAIT, child.child.wait())
            .await
            .context("the killed process did not end")??;
        // An agent's end is reported now, as part of the fault, not again as a surprise; the
        // plant's or the coordinator's is the run's end and is reported as such.
        child.ended = !agents.is_empty();
        Ok(format!(
            "killed {name} (pid {pid}){}: {}",
            taking(&agents),
            children::describe(status)
        ))
    }

    /// The agents a process fault on `name` takes (none for the plant or the coordinator).
    fn agents_taken(&self, name: &str) -> Vec<u16> {
        self.agent_process(name)
            .map(|p| p.agents.clone())
            .unwrap_or_default()
    }

    fn stall(&mut self, name: &str, until: Option<ResumeAt>) -> anyhow::Result<String> {
        let agents = taking(&self.agents_taken(name));
        let child = self.running(name)?;
        let pid = child.pid;
        signal(pid, Signal::SIGSTOP)?;
        if let Some(until) = until {
            self.resumes.push((until, name.to_string()));
            return Ok(format!(
                "stalled {name} (pid {pid}){agents} until {until:?}"
            ));
        }
        Ok(format!("stalled {name} (pid {pid}){agents}"))
    }

    fn resume(&mut self, name: &str) -> anyhow::Result<String> {
        let agents = taking(&self.agents_taken(name));
        let child = self.running(name)?;
        signal(child.pid, Signal::SIGCONT)?;
        Ok(format!("resumed {name} (pid {}){agents}", child.pid))
    }

    /// The first agent of `name`, if it names an agent process that can be restarted (one
    /// that is gone).
    fn restartable(&mut self, name: &str) -> anyhow::Result<u16> {
        let Some(id) = self.agents_taken(name).first().copied() else {
            bail!("only agents can be restarted, not {name}");
        };
        if !self.children.iter().any(|c| c.name == name) {
            bail!("the run has no process {name:?}");
        }
        if let Ok(child) = self.running(name) {
            bail!("{name} (pid {}) is still running; kill it first", child.pid);
        }
        Ok(id)
    }

    /// A new agent process for a vessel whose agent is gone (the caller has reported the old
    /// one's end, [`Fleet::report_ended_agent`]).
    fn restart(&mut self, name: &str) -> anyhow::Result<String> {
        self.restartable(name)?;
        let Some(process) = self.agent_process(name).cloned() else {
            bail!("only agents can be restarted, not {name}");
        };
        self.spawn_agents(&process, true)?;
        let pid = self.children.last().map_or(0, |c| c.pid);
        Ok(format!(
            "restarted {name} (pid {pid}){}",
            taking(&process.agents)
        ))
    }

    /// Stalls whose time is up end now.
    pub(crate) fn resume_due(&mut self) {
        let now = tokio::time::Instant::now();
        let tick = self.tick;
        let is_due = |at: &ResumeAt| match *at {
            ResumeAt::Wall(instant) => instant <= now,
            ResumeAt::Tick(resume_tick) => resume_tick <= tick,
        };
        let due: Vec<String> = self
            .resumes
            .iter()
            .filter(|(at, _)| is_due(at))
            .map(|(_, name)| name.clone())
            .collect();
        self.resumes.retain(|(at, _)| !is_due(at));
        for name in due {
            if let Err(error) = self.resume(&name) {
                errln!("warning: resuming {name}: {error:#}");
            }
        }
    }
}

/// `, with its agents 1, 2, 3` when a process fault takes more than one agent (`, with its 50
/// agents 1 to 50` for more than a line's worth).
pub(crate) fn taking(agents: &[u16]) -> String {
    match agents {
        [] | [_] => String::new(),
        [first, .., last] if agents.len() > 8 => {
            format!(", with its {} agents {first} to {last}", agents.len())
        }
        _ => {
            let ids: Vec<String> = agents.iter().map(u16::to_string).collect();
            format!(", with its agents {}", ids.join(", "))
        }
    }
}

fn signal(pid: u32, signal: Signal) -> anyhow::Result<()> {
    let raw = i32::try_from(pid).context("pid out of range")?;
    kill(Pid::from_raw(raw), signal).with_context(|| format!("signalling pid {pid}"))
}

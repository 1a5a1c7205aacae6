//! The coordinator's protocol with `fleet run`: one line per event on its stdout, and one JSON
//! line per message from `fleet` on its stdin ([`FromLauncher`], with `--launcher`).

use msgs::faults::LinkFault;
use serde::{Deserialize, Serialize};

/// The services exist and the setups are published: the other processes may start.
pub const READY: &str = "READY";
/// `PROGRESS <tick> <total>`
pub const PROGRESS: &str = "PROGRESS";
/// `DONE <completed:true|false>`
pub const DONE: &str = "DONE";
/// `FAULT <index>`: the plant waits until `fleet` has applied scripted fault `index`.
pub const FAULT: &str = "FAULT";
/// `RESULTS_LOST <reason>`: `summary.json` could not be written (a full disk); on stdout, which
/// needs no disk, so that `fleet` can say why.
pub const RESULTS_LOST: &str = "RESULTS_LOST";

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Line {
    Ready,
    Progress { tick: u64, total: u64 },
    Done { completed: bool },
    Fault { index: u32 },
    ResultsLost { reason: String },
}

/// What `fleet` tells the coordinator about the processes it owns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum FromLauncher {
    /// Scripted fault `index` has been applied (the process is dead, stopped or started).
    Applied { index: u32 },
    /// A fault asked for on the command line (`fleet kill|stall|... RUN AGENT`), applied.
    Live { agent: u16, fault: LiveFault },
    /// A process of the fleet ended, and how.
    Exited {
        process: String,
        status: ProcessExit,
    },
}

/// How a process of the fleet ended, as `fleet` saw it reaped.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ProcessExit {
    /// It exited with this status.
    Code(i32),
    /// A signal ended it (its name: `SIGKILL`).
    Signal(String),
}

impl ProcessExit {
    /// Exited with status 0: the process left as it should.
    pub fn is_clean(&self) -> bool {
        matches!(self, ProcessExit::Code(0))
    }

    /// What an end that no fault explains counts as in `summary.json`'s `faults`.
    pub fn fault_kind(&self) -> &'static str {
        match self {
            ProcessExit::Code(_) => "exit",
            ProcessExit::Signal(_) => "kill",
        }
    }
}

impl std::fmt::Display for ProcessExit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProcessExit::Code(code) => write!(f, "exited with status {code}"),
            ProcessExit::Signal(signal) => write!(f, "killed by signal {signal}"),
        }
    }
}

/// A fault asked for on a running fleet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum LiveFault {
    Kill,
    Stall,
    Resume,
    Restart,
    /// Outgoing messages delayed or dropped for `for_ticks` ticks.
    Link {
        fault: LinkFault,
        for_ticks: u64,
    },
}

impl LiveFault {
    pub fn name(&self) -> &'static str {
        match self {
            LiveFault::Kill => "kill",
            LiveFault::Stall => "stall",
            LiveFault::Resume => "resume",
            LiveFault::Restart => "restart",
            LiveFault::Link { fault, .. } => fault.name(),
        }
    }
}

impl FromLauncher {
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    pub fn parse(line: &str) -> Option<Self> {
        serde_json::from_str(line).ok()
    }
}

pub fn progress_line(tick: u64, total: u64) -> String {
    format!("{PROGRESS} {tick} {total}")
}

pub fn parse(line: &str) -> Option<Line> {
    let mut words = line.split_whitespace();
    match words.next()? {
        READY => Some(Line::Ready),
        PROGRESS => Some(Line::Progress {
            tick: words.next()?.parse().ok()?,
            total: words.next()?.parse().ok()?,
        }),
        DONE => Some(Line::Done {
            completed: words.next()? == "true",
        }),
        FAULT => Some(Line::Fault {
            index: words.next()?.parse().ok()?,
        }),
        RESULTS_LOST => Some(Line::ResultsLost {
            reason: line
                .trim_start()
                .strip_prefix(RESULTS_LOST)?
                .trim()
                .to_string(),
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_round_trip() {
        assert_eq!(parse(READY), Some(Line::Ready));
        assert_eq!(
            parse(&progress_line(3, 80)),
            Some(Line::Progress { tick: 3, total: 80 })
        );
        assert_eq!(parse("DONE false"), Some(Line::Done { completed: false }));
        assert_eq!(parse("noise"), None);
        assert_eq!(parse("FAULT 3"), Some(Line::Fault { index: 3 }));
        assert_eq!(
            parse("RESULTS_LOST disk full writing summary.json"),
            Some(Line::ResultsLost {
                reason: "disk full writing summary.json".into()
            })
        );
    }

    #[test]
    fn launcher_messages_round_trip() {
        for message in [
            FromLauncher::Applied { index: 2 },
            FromLauncher::Live {
                agent: 3,
                fault: LiveFault::Link {
                    fault: LinkFault::Drop { fraction: 0.5 },
                    for_ticks: 10,
                },
            },
            FromLauncher::Exited {
                process: "agent-3".into(),
                status: ProcessExit::Signal("SIGKILL".into()),
            },
        ] {
            assert_eq!(FromLauncher::parse(&message.to_line()), Some(message));
        }
        assert_eq!(
            FromLauncher::parse("{\"applied\":{\"index\":1,\"x\":0}}"),
            None
        );
        assert_eq!(
            FromLauncher::parse(r#"{"exited":{"process":"agent-3","status":"SIGKILL"}}"#),
            None,
            "an end is a code or a signal"
        );
    }
}

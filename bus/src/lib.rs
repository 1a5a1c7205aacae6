//! The fleet's bus: iceoryx2 shared-memory publish/subscribe, carrying `msgs`'s bytes.
//!
//! One [`Bus`] per process wraps one iceoryx2 node. Every service name starts with the run id
//! (`dmpc/<run>/...`), so two fleets on one machine never hear each other. The coordinator
//! creates every service with limits sized from the scenario ([`FleetSizing`]); the other
//! processes open them.

// The one module with `unsafe`: a futex word in a shared-memory mapping (see its header).
#[allow(unsafe_code)]
mod bell;
pub mod clock;
pub mod files;
pub mod logging;
mod ports;
mod ringer;
mod topic;

use std::time::{Duration, Instant};

use iceoryx2::node::{NodeView, NodeWaitFailure};
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::signal::SignalHandler;
use msgs::coordinator_to_all::RunControl;
use msgs::{RunId, Validate};
use serde::de::DeserializeOwned;

use bell::{Bell, Rang};
use ports::Wake;
pub use ports::{Payload, Publisher, Received, ServiceHandle, Subscriber};
pub use ringer::Ringer;
pub use topic::{Shard, Topic};

type IpcPublisher = iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>;
type IpcSubscriber = iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>;
type IpcService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>;

/// Environment variable that overrides the shared-memory file prefix (tests use a unique one
/// each, so that what a test leaves behind can be found and nothing else is touched).
pub const PREFIX_ENV: &str = "DMPC_IOX2_PREFIX";
const DEFAULT_PREFIX: &str = "dmpc_";
/// iceoryx2's root folder (nodes, static service configurations, sockets): in shared memory,
/// like the segments. Under the default `/tmp/iceoryx2/` on this machine's ext4, creating
/// those files was a quarter of a 1000-agent fleet's start-up CPU: the kernel scans for a free
/// inode past every one deleted recently (HISTORY.md "From the report of 2026-12-22", 5.2).
pub const ICEORYX2_ROOT: &str = "/dev/shm/iceoryx2/";

#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("iceoryx2 configuration: {0}")]
    Config(String),
    #[error("cannot create the iceoryx2 node: {0}")]
    Node(String),
    #[error("service {service}: {reason}")]
    Service { service: String, reason: String },
    #[error(
        "service {service} did not appear within {waited_ms} ms (is the coordinator running?)"
    )]
    ServiceMissing { service: String, waited_ms: u128 },
    #[error("sending on {service}: {reason}")]
    Send { service: String, reason: String },
    #[error("receiving on {service}: {reason}")]
    Receive { service: String, reason: String },
    #[error("termination requested by signal")]
    Terminated,
}

/// iceoryx2 limits of every service of a run, derived from the scenario so that large fleets
/// fit (the library's defaults allow only a handful of ports per service).
#[derive(Debug, Clone, Copy)]
pub struct FleetSizing {
    pub vessels: usize,
    /// Largest number of neighbours any vessel has (subscribers of one trajectory service).
    pub max_degree: usize,
}

impl FleetSizing {
    /// Head-room for processes that restart while their dead predecessor is not yet cleaned up.
    const SPARE: usize = 4;
    /// For questions about a topic that do not depend on the fleet (whether it wakes).
    const ANY: FleetSizing = FleetSizing {
        vessels: 1,
        max_degree: 1,
    };

    fn nodes(&self) -> usize {
        self.vessels + 2 + Self::SPARE
    }

    /// Publishers of one shard's service.
    fn shard_vessels(&self) -> usize {
        self.vessels.min(usize::from(topic::SHARD_VESSELS))
    }
}

/// Set by `fleet` for its children: they get SIGTERM when `fleet` dies, even by SIGKILL, so
/// that no process of a fleet outlives its supervisor.
pub const EXIT_WITH_PARENT_ENV: &str = "DMPC_EXIT_WITH_PARENT";

/// With [`EXIT_WITH_PARENT_ENV`] set: asks the kernel for SIGTERM when the parent dies (and
/// leaves at once if it already has). Call first thing in `main`.
pub fn exit_with_parent() -> std::io::Result<()> {
    if std::env::var_os(EXIT_WITH_PARENT_ENV).is_none() {
        return Ok(());
    }
    nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM)?;
    // The parent may have died before the request: then we are init's (or a subreaper's).
    let parent = std::env::var(EXIT_WITH_PARENT_ENV).unwrap_or_default();
    if parent != nix::unistd::getppid().to_string() {
        return Err(std::io::Error::other(
            "the fleet that started this process is gone",
        ));
    }
    Ok(())
}

/// The shared-memory prefix this process uses.
pub fn prefix() -> String {
    std::env::var(PREFIX_ENV).unwrap_or_else(|_| DEFAULT_PREFIX.to_string())
}

fn iceoryx_config() -> Result<Config, BusError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix().as_bytes())
        .map_err(|e| BusError::Config(format!("prefix {:?}: {e:?}", prefix())))?;
    let root = Path::new(ICEORYX2_ROOT.as_bytes())
        .map_err(|e| BusError::Config(format!("root {ICEORYX2_ROOT}: {e:?}")))?;
    config.global.set_root_path(&root);
    // iceoryx2 by default scans every node of the prefix for dead ones (reading each node's
    // details file) whenever a node is made or dropped and whenever a service is opened: a
    // dozen scans per process, each as long as the fleet, which made a large fleet's start-up
    // quadratic (HISTORY.md "From 3.2"). Dead nodes are cleaned up explicitly instead: by `fleet`
    // and the coordinator before a run ([`cleanup_dead_nodes`]) and by the coordinator's
    // watch during it ([`Bus::reap_dead_processes`]).
    config.global.node.cleanup_dead_nodes_on_creation = false;
    config.global.node.cleanup_dead_nodes_on_destruction = false;
    config.global.service.cleanup_dead_nodes_on_open = false;
    install_as_global(&config)?;
    Ok(config)
}

/// Makes `config` iceoryx2's process-wide configuration too. Every node gets `config`
/// explicitly, but iceoryx2 falls back to its global configuration internally (for instance
/// when it cleans up a dead node without details); without a config file that global one is
/// searched for on disk, warned about, and has the default prefix. The only way to set it is a
/// file, so the configuration is written to one (same content for every process of a prefix).
fn install_as_global(config: &Config) -> Result<(), BusError> {
    let text =
        toml::to_string(config).map_err(|e| BusError::Config(format!("serialising: {e}")))?;
    let path = std::env::temp_dir().join(format!("{}iceoryx2.toml", prefix()));
    // Every process of a prefix writes the same text: only the first needs to (a file
    // created is a start-up cost, see `ICEORYX2_ROOT`).
    if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
        // Write-then-rename: processes starting together never read a half-written file.
        // Threads of one process (tests) must not share a partial file either.
        static PARTIALS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let partial = path.with_extension(format!(
            "toml.{}.{}",
            std::process::id(),
            PARTIALS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        ));
        std::fs::write(&partial, text)
            .and_then(|()| std::fs::rename(&partial, &path))
            .map_err(|e| BusError::Config(format!("writing {}: {e}", path.display())))?;
    }
    let file = FilePath::new(path.to_string_lossy().as_bytes())
        .map_err(|e| BusError::Config(format!("config path: {e:?}")))?;
    Config::setup_global_config_from_file(&file)
        .map(|_| ())
        .map_err(|e| BusError::Config(format!("loading {}: {e:?}", path.display())))
}

/// Removes what crashed processes of earlier runs left in shared memory. Returns how many dead
/// nodes were cleaned up.
pub fn cleanup_dead_nodes() -> Result<u64, BusError> {
    let config = iceoryx_config()?;
    let mut cleaned = 0;
    Node::<ipc::Service>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            if view
                .blocking_remove_stale_resources(Duration::from_millis(500))
                .is_ok()
            {
                cleaned += 1;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::Node(format!("listing nodes: {e:?}")))?;
    let bells = bell::remove_stale_bells(&prefix());
    if bells > 0 {
        tracing::debug!(bells, "removed the bells of dead creators");
    }
    Ok(cleaned)
}

/// How often a process may list iceoryx2's nodes (dead-node detection) in a fleet of
/// `processes`: at least `base`, and 1 ms per process. A listing reads (and parses) every
/// node's details file, so its cost grows with the fleet; with the period growing alike, a
/// watcher's cost per second stays what it is in a fleet of a few hundred.
pub fn node_watch_period(base: Duration, processes: usize) -> Duration {
    base.max(Duration::from_millis(processes as u64))
}

/// How often [`Bus::wait_for`] looks on a topic without a bell (a setup), and at most how
/// long it sleeps on one with a bell (`Collected`), whose ring ends the sleep. It was
/// 2 ms: at the end of a 1000-agent run, every agent waiting for `Collected` woke 500 times a
/// second and starved the coordinator that was to send it (HISTORY.md "From 3.2").
const WAIT_FOR_POLL: Duration = Duration::from_millis(20);

/// How often a process waiting for a subscriber slot (the setup service) looks for one.
const SUBSCRIBER_SLOT_POLL: Duration = Duration::from_millis(20);
/// One process's connection to the bus.
#[derive(Debug)]
pub struct Bus {
    node: Node<ipc::Service>,
    run: RunId,
}

impl Bus {
    /// `process` names the node (e.g. `agent-3`), which shows in iceoryx2's node list.
    pub fn new(run: &RunId, process: &str) -> Result<Self, BusError> {
        let config = iceoryx_config()?;
        let name = NodeName::new(&format!("{run}/{process}"))
            .map_err(|e| BusError::Node(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .create::<ipc::Service>()
            .map_err(|e| BusError::Node(format!("{e:?}")))?;
        Ok(Self {
            node,
            run: run.clone(),
        })
    }

    pub fn run(&self) -> &RunId {
        &self.run
    }

    /// iceoryx2's dead-node detection, for this run: the processes (`agent-3`, `plant`, ...)
    /// whose node is dead, i.e. whose process ended without releasing its resources (SIGKILL,
    /// a crash). Their stale resources are removed here, which frees their port slots for a
    /// restarted process; each dead process is therefore reported once.
    pub fn reap_dead_processes(&self) -> Result<Vec<String>, BusError> {
        let mut dead = Vec::new();
        let own_prefix = format!("{}/", self.run);
        Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = state {
                let name = view
                    .details()
                    .as_ref()
                    .and_then(|d| d.name().as_str().strip_prefix(&own_prefix).map(String::from));
                if let Some(name) = name {
                    if let Err(error) = view.blocking_remove_stale_resources(Duration::from_millis(500)) {
                        tracing::warn!(process = %name, ?error, "could not remove a dead node's resources");
                    }
                    dead.push(name);
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BusError::Node(format!("listing nodes: {e:?}")))?;
        Ok(dead)
    }

    /// Sleeps for `period`; fails with [`BusError::Terminated`] on SIGINT or SIGTERM, which
    /// iceoryx2 catches so that the process can drop its ports and leave nothing behind.
    ///
    /// Any other signal (iceoryx2 catches SIGCONT, SIGTSTP, SIGUSR1 and more, so each one cuts
    /// a sleep short) returns early with `Ok`: every caller waits in a loop that looks again,
    /// and a `fleet resume` after a stall, or a burst of SIGCONTs, must not end the run.
    pub fn wait(&self, period: Duration) -> Result<(), BusError> {
        match self.node.wait(period) {
            Ok(()) => Ok(()),
            Err(NodeWaitFailure::TerminationRequest) => Err(BusError::Terminated),
            // The signal that cut the sleep is still the last one caught: was it SIGINT/SIGTERM?
            Err(NodeWaitFailure::Interrupt) if SignalHandler::termination_requested() => {
                Err(BusError::Terminated)
            }
            Err(NodeWaitFailure::Interrupt) => Ok(()),
        }
    }

    /// Receives from `subscriber` until `accept` takes a message (returning `Some`) or `timeout`
    /// passes, waiting between looks ([`Bus::wait_for_message`]).
    /// Messages that do not decode are logged and skipped; `accept` sees the valid ones.
    pub fn wait_for<T: DeserializeOwned + Validate, R>(
        &self,
        subscriber: &Subscriber,
        timeout: Duration,
        mut accept: impl FnMut(T) -> Option<R>,
    ) -> Result<Option<R>, BusError> {
        self.wait_for_payload(subscriber, timeout, |payload| match payload.decode::<T>() {
            Ok(message) => accept(message),
            Err(error) => {
                tracing::warn!(%error, service = %subscriber.name, "dropped an invalid message");
                None
            }
        })
    }

    /// [`Self::wait_for`] over the payloads as they are: `accept` may [`Payload::peek`] at a
    /// message before it decodes it.
    pub fn wait_for_payload<R>(
        &self,
        subscriber: &Subscriber,
        timeout: Duration,
        mut accept: impl FnMut(&Payload) -> Option<R>,
    ) -> Result<Option<R>, BusError> {
        let start = Instant::now();
        loop {
            while let Some(payload) = subscriber.receive_payload()? {
                if let Some(result) = accept(&payload) {
                    return Ok(Some(result));
                }
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Ok(None);
            }
            // A waking topic's send ends this at once (the coordinator's `Collected`, which
            // every process waits for at its end).
            self.wait_for_message(subscriber, WAIT_FOR_POLL.min(timeout - waited))?;
        }
    }

    /// Waits for the coordinator's [`RunControl::Collected`] on `control`, at most `timeout`.
    /// A process calls it after its last message and before it exits, so that its publishers'
    /// shared memory outlives the reading of that message. Returns whether it came.
    pub fn wait_until_collected(
        &self,
        control: &Subscriber,
        timeout: Duration,
    ) -> Result<bool, BusError> {
        let collected = |message: RunControl| (message == RunControl::Collected).then_some(());
        Ok(self.wait_for(control, timeout, collected)?.is_some())
    }

    /// Creates `topic`'s service, sized for the fleet. Only the coordinator calls this.
    pub fn create_service(
        &self,
        topic: &Topic,
        sizing: FleetSizing,
    ) -> Result<ServiceHandle, BusError> {
        let name = topic.service_name(&self.run);
        let limits = topic.limits(sizing);
        // The bell first: whoever finds the data service finds its wake-ups too.
        let wake = if limits.wakes {
            Some(self.create_wake(topic)?)
        } else {
            None
        };
        let service = self
            .builder(&name)?
            .publish_subscribe::<[u8]>()
            .max_publishers(limits.publishers)
            .max_subscribers(limits.subscribers)
            .max_nodes(sizing.nodes())
            .subscriber_max_buffer_size(limits.buffer)
            .history_size(limits.history)
            .enable_safe_overflow(limits.safe_overflow)
            .create()
            .map_err(|e| BusError::Service {
                service: name.clone(),
                reason: format!("create: {e:?}"),
            })?;
        Ok(ServiceHandle {
            service,
            name,
            buffer: limits.buffer,
            resizable: limits.resizable,
            wake,
            shard: topic.shard(),
        })
    }

    /// The bell of a waking topic. The shards of a sharded topic share one (each shard's
    /// creation opens what the first made): its ringers are the whole fleet's, and each ring
    /// announces its shard's number.
    fn create_wake(&self, topic: &Topic) -> Result<Wake, BusError> {
        let path = self.bell_path(topic);
        let bell = Bell::create(path.clone()).map_err(|e| BusError::Service {
            service: topic.bell_name(&self.run),
            reason: format!("create: {e}"),
        })?;
        Ok(Wake {
            path,
            _created: Some(bell),
        })
    }

    fn bell_path(&self, topic: &Topic) -> std::path::PathBuf {
        Bell::path(&prefix(), &topic.bell_name(&self.run))
    }

    /// Opens `topic`'s service, retrying until it exists or `timeout` passes.
    pub fn open_service(
        &self,
        topic: &Topic,
        timeout: Duration,
    ) -> Result<ServiceHandle, BusError> {
        let name = topic.service_name(&self.run);
        let start = Instant::now();
        loop {
            match self.builder(&name)?.publish_subscribe::<[u8]>().open() {
                Ok(service) => {
                    let buffer = service.static_config().subscriber_max_buffer_size();
                    let limits = topic.limits(FleetSizing::ANY);
                    let wake = if limits.wakes {
                        Some(Wake {
                            path: self.bell_path(topic),
                            _created: None,
                        })
                    } else {
                        None
                    };
                    return Ok(ServiceHandle {
                        service,
                        name,
                        buffer,
                        resizable: limits.resizable,
                        wake,
                        shard: topic.shard(),
                    });
                }
                Err(_) if start.elapsed() < timeout => self.wait(Duration::from_millis(10))?,
                Err(e) => {
                    tracing::debug!(service = %name, error = ?e, "open failed");
                    return Err(BusError::ServiceMissing {
                        service: name,
                        waited_ms: timeout.as_millis(),
                    });
                }
            }
        }
    }

    /// Waits until `subscriber` may have a message, at most `timeout`. On a waking topic this
    /// sleeps on the topic's bell and returns as soon as a publisher has sent (a ring that
    /// came before the call returns at once, so none is lost); elsewhere it sleeps `timeout`.
    /// The caller then receives: a wake-up is a hint, not a message. On a sharded waking
    /// topic, a receive looks only at the shards whose rings a wait has collected (and at all
    /// of them before the first wait), so a message is seen after the wait that follows its
    /// send. Fails with [`BusError::Terminated`] on SIGINT or SIGTERM.
    pub fn wait_for_message(
        &self,
        subscriber: &Subscriber,
        timeout: Duration,
    ) -> Result<(), BusError> {
        let Some(listener) = &subscriber.listener else {
            return self.wait(timeout);
        };
        match listener.wait(timeout) {
            // Interrupted by a signal: let the node say whether it was a termination request.
            Rang::Interrupted => self.wait(Duration::ZERO),
            Rang::Yes | Rang::TimedOut => {
                subscriber.collect_announcements(listener);
                subscriber.collected.set(true);
                // A termination request that came during the wait is seen here at the latest
                // (a signal that came just before it did not interrupt it).
                if SignalHandler::termination_requested() {
                    Err(BusError::Terminated)
                } else {
                    Ok(())
                }
            }
        }
    }

    /// Like [`Self::wait_for_message`] until the instant `deadline`: a bell's timeout is a
    /// high-resolution timer, so no margin of short sleeps is needed (docs/REALTIME.md
    /// "Timers": the plant's ticks 0.25 ms late at the median). Real-time clocks use it.
    pub fn wait_for_message_until(
        &self,
        subscriber: &Subscriber,
        deadline: Instant,
    ) -> Result<(), BusError> {
        self.wait_for_message(
            subscriber,
            deadline.saturating_duration_since(Instant::now()),
        )
    }

    fn builder(
        &self,
        name: &str,
    ) -> Result<iceoryx2::service::builder::Builder<ipc::Service>, BusError> {
        let service_name = ServiceName::new(name).map_err(|e| BusError::Service {
            service: name.to_string(),
            reason: format!("bad name: {e:?}"),
        })?;
        Ok(self.node.service_builder(&service_name))
    }
}

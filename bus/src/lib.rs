//! The fleet's bus: iceoryx2 shared-memory publish/subscribe, carrying `msgs`'s bytes.
//!
//! One [`Bus`] per process wraps one iceoryx2 node. Every service name starts with the run id
//! (`dmpc/<run>/...`), so two fleets on one machine never hear each other. The coordinator
//! creates every service with limits sized from the scenario ([`FleetSizing`]); the other
//! processes open them.

pub mod logging;
mod topic;

use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use msgs::{DecodeError, RunId, Validate};
use serde::{de::DeserializeOwned, Serialize};

pub use topic::Topic;

type IpcPublisher = iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>;
type IpcSubscriber = iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>;
type IpcService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>;

/// Environment variable that overrides the shared-memory file prefix (tests use a unique one
/// each, so that what a test leaves behind can be found and nothing else is touched).
pub const PREFIX_ENV: &str = "DMPC_IOX2_PREFIX";
const DEFAULT_PREFIX: &str = "dmpc_";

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

    fn nodes(&self) -> usize {
        self.vessels + 2 + Self::SPARE
    }
}

/// The shared-memory prefix this process uses.
pub fn prefix() -> String {
    std::env::var(PREFIX_ENV).unwrap_or_else(|_| DEFAULT_PREFIX.to_string())
}

fn iceoryx_config() -> Result<Config, BusError> {
    // An explicit configuration: no search for a config file, and so no warning about it.
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix().as_bytes())
        .map_err(|e| BusError::Config(format!("prefix {:?}: {e:?}", prefix())))?;
    Ok(config)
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
    Ok(cleaned)
}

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

    /// Sleeps for `period`; fails with [`BusError::Terminated`] on SIGINT or SIGTERM, which
    /// iceoryx2 catches so that the process can drop its ports and leave nothing behind.
    pub fn wait(&self, period: Duration) -> Result<(), BusError> {
        self.node.wait(period).map_err(|_| BusError::Terminated)
    }

    /// Creates `topic`'s service, sized for the fleet. Only the coordinator calls this.
    pub fn create_service(
        &self,
        topic: &Topic,
        sizing: FleetSizing,
    ) -> Result<ServiceHandle, BusError> {
        let name = topic.service_name(&self.run);
        let limits = topic.limits(sizing);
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
        })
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
                    return Ok(ServiceHandle {
                        service,
                        name,
                        buffer,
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

/// An open service, from which publishers and subscribers are made.
#[derive(Debug)]
pub struct ServiceHandle {
    service: IpcService,
    name: String,
    buffer: usize,
}

impl ServiceHandle {
    pub fn publisher(&self) -> Result<Publisher, BusError> {
        let inner = self
            .service
            .publisher_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| BusError::Service {
                service: self.name.clone(),
                reason: format!("publisher: {e:?}"),
            })?;
        Ok(Publisher {
            inner,
            name: self.name.clone(),
            buffer: Vec::with_capacity(4096),
        })
    }

    pub fn subscriber(&self) -> Result<Subscriber, BusError> {
        let inner = self
            .service
            .subscriber_builder()
            .buffer_size(self.buffer)
            .create()
            .map_err(|e| BusError::Service {
                service: self.name.clone(),
                reason: format!("subscriber: {e:?}"),
            })?;
        Ok(Subscriber {
            inner,
            name: self.name.clone(),
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Publishes `msgs` messages; encodes into a reused buffer, then copies into shared memory.
#[derive(Debug)]
pub struct Publisher {
    inner: IpcPublisher,
    name: String,
    buffer: Vec<u8>,
}

impl Publisher {
    pub fn send<T: Serialize>(&mut self, message: &T) -> Result<(), BusError> {
        msgs::encode_into(message, &mut self.buffer);
        self.send_bytes_from_buffer()
    }

    /// Sends raw bytes as they are (used by tests to inject malformed messages).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), BusError> {
        self.buffer.clear();
        self.buffer.extend_from_slice(bytes);
        self.send_bytes_from_buffer()
    }

    fn send_bytes_from_buffer(&mut self) -> Result<(), BusError> {
        let error = |e: String| BusError::Send {
            service: self.name.clone(),
            reason: e,
        };
        let sample = self
            .inner
            .loan_slice_uninit(self.buffer.len())
            .map_err(|e| error(format!("{e:?}")))?;
        let sample = sample.write_from_slice(&self.buffer);
        sample.send().map_err(|e| error(format!("{e:?}")))?;
        Ok(())
    }

    /// Connects subscribers that appeared since the last send, delivering the history to them.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.inner.update_connections().map_err(|e| BusError::Send {
            service: self.name.clone(),
            reason: format!("{e:?}"),
        })
    }
}

/// Receives `msgs` messages.
#[derive(Debug)]
pub struct Subscriber {
    inner: IpcSubscriber,
    name: String,
}

/// One received payload: a decoded message, or the reason it was dropped.
pub type Received<T> = Result<T, DecodeError>;

impl Subscriber {
    /// The next message, if any. A payload that does not decode is returned as `Some(Err(..))`
    /// so the caller can count it and go on; it is never a reason to stop.
    pub fn receive<T: DeserializeOwned + Validate>(&self) -> Result<Option<Received<T>>, BusError> {
        match self.inner.receive() {
            Ok(Some(sample)) => Ok(Some(msgs::decode(sample.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(BusError::Receive {
                service: self.name.clone(),
                reason: format!("{e:?}"),
            }),
        }
    }
}

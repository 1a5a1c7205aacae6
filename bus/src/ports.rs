//! The ports of one process: the services it opened, and the publishers and subscribers made
//! from them.

use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use msgs::{DecodeError, Validate};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::bell::{Bell, BellListener};
use crate::ringer::Ringer;
use crate::{Bus, BusError, IpcPublisher, IpcService, IpcSubscriber, Shard, SUBSCRIBER_SLOT_POLL};

type IpcSample = iceoryx2::sample::Sample<ipc::Service, [u8], ()>;

/// An open service, from which publishers and subscribers are made.
#[derive(Debug)]
pub struct ServiceHandle {
    pub(crate) service: IpcService,
    pub(crate) name: String,
    pub(crate) buffer: usize,
    /// Publishers' shared memory may grow ([`crate::Topic`]'s limits).
    pub(crate) resizable: bool,
    /// The bell of a waking topic.
    pub(crate) wake: Option<Wake>,
    /// The shard of a sharded topic: its wake-ups' event id.
    pub(crate) shard: Option<Shard>,
}

/// Where a waking topic's bell is; its creator (the coordinator) holds it for the run.
#[derive(Debug)]
pub(crate) struct Wake {
    pub(crate) path: std::path::PathBuf,
    pub(crate) _created: Option<Bell>,
}

impl ServiceHandle {
    /// The event id its rings announce: a sharded topic's shard number; none on the others.
    fn event_id(&self) -> Option<usize> {
        self.shard.map(Shard::index)
    }

    /// A publisher whose shared memory is sized for messages of up to `largest_message` bytes
    /// (see [`msgs::encoded_len`]), with a factor two of head-room. A larger message is a send
    /// error, except on the one resizable topic (the plant's log), whose segment grows; a
    /// grown segment can be lost to a subscriber that maps it after the publisher has exited,
    /// so the size is stated up front there too.
    pub fn publisher(&self, largest_message: usize) -> Result<Publisher, BusError> {
        let initial_max_slice_len = (2 * largest_message).next_power_of_two().max(256);
        let strategy = if self.resizable {
            AllocationStrategy::PowerOfTwo
        } else {
            AllocationStrategy::Static
        };
        let inner = self
            .service
            .publisher_builder()
            .initial_max_slice_len(initial_max_slice_len)
            .allocation_strategy(strategy)
            .create()
            .map_err(|e| BusError::Service {
                service: self.name.clone(),
                reason: format!("publisher: {e:?}"),
            })?;
        let notifier = match &self.wake {
            Some(wake) => Some((self.open_bell(wake)?, self.event_id())),
            None => None,
        };
        Ok(Publisher {
            inner,
            name: self.name.clone(),
            buffer: Vec::with_capacity(initial_max_slice_len),
            largest_message: (!self.resizable).then_some(initial_max_slice_len),
            notifier,
        })
    }

    pub fn subscriber(&self) -> Result<Subscriber, BusError> {
        Subscriber::over(std::slice::from_ref(self))
    }

    fn subscribe(&self) -> Result<IpcSubscriber, BusError> {
        self.service
            .subscriber_builder()
            .buffer_size(self.buffer)
            .create()
            .map_err(|e| BusError::Service {
                service: self.name.clone(),
                reason: format!("subscriber: {e:?}"),
            })
    }

    fn open_bell(&self, wake: &Wake) -> Result<Bell, BusError> {
        Bell::open(wake.path.clone()).map_err(|e| BusError::Service {
            service: self.name.clone(),
            reason: format!("its bell: {e}"),
        })
    }

    fn listener(&self) -> Result<Option<BellListener>, BusError> {
        match &self.wake {
            Some(wake) => Ok(Some(self.open_bell(wake)?.listener())),
            None => Ok(None),
        }
    }

    /// A subscriber, waiting up to `timeout` for a free slot when the service's subscriber
    /// limit is reached (the setup service serves a few processes at a time).
    pub fn subscriber_waiting(&self, bus: &Bus, timeout: Duration) -> Result<Subscriber, BusError> {
        let start = Instant::now();
        let max = self.service.static_config().max_subscribers();
        loop {
            // A failed attempt costs iceoryx2 its error reporting; with hundreds of processes
            // waiting, trying blindly took most of a large fleet's start-up. Look first.
            if self.subscriber_count() >= max && start.elapsed() < timeout {
                bus.wait(SUBSCRIBER_SLOT_POLL)?;
                continue;
            }
            match self.subscriber() {
                Err(error) if start.elapsed() < timeout => {
                    tracing::debug!(%error, "no subscriber slot yet; waiting");
                    bus.wait(SUBSCRIBER_SLOT_POLL)?;
                }
                result => return result,
            }
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether the process that created this waking topic's service (the coordinator) still
    /// lives, from the lock it holds on the topic's bell; `None` for a topic without one.
    pub fn creator_alive(&self) -> Option<bool> {
        self.wake.as_ref().map(|wake| crate::bell::held(&wake.path))
    }

    /// Subscribers currently connected, across all processes.
    pub fn subscriber_count(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }
}

/// Publishes `msgs` messages; encodes into a reused buffer, then copies into shared memory.
#[derive(Debug)]
pub struct Publisher {
    inner: IpcPublisher,
    name: String,
    buffer: Vec<u8>,
    /// The largest message that fits, on a topic whose shared memory does not grow.
    largest_message: Option<usize>,
    /// Rings a waking topic's bell after each send, announcing a sharded topic's shard.
    notifier: Option<(Bell, Option<usize>)>,
}

impl Publisher {
    pub fn send<T: Serialize>(&mut self, message: &T) -> Result<(), BusError> {
        self.publish(message)?;
        self.wake()
    }

    /// The first half of [`Self::send`]: the message goes into every subscriber's queue, and
    /// nobody is woken yet. A real-time plant times the two halves apart.
    pub fn publish<T: Serialize>(&mut self, message: &T) -> Result<(), BusError> {
        msgs::encode_into(message, &mut self.buffer);
        self.deliver_buffer()
    }

    /// The second half of [`Self::send`]: rings a waking topic's bell (nothing elsewhere).
    pub fn wake(&self) -> Result<(), BusError> {
        if let Some((bell, announce)) = &self.notifier {
            bell.ring(*announce).map_err(|e| BusError::Send {
                service: self.name.clone(),
                reason: format!("ringing: {e}"),
            })?;
        }
        Ok(())
    }

    /// Sends raw bytes as they are (used by tests to inject malformed messages).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), BusError> {
        self.buffer.clear();
        self.buffer.extend_from_slice(bytes);
        self.deliver_buffer()?;
        self.wake()
    }

    fn deliver_buffer(&mut self) -> Result<(), BusError> {
        let error = |e: String| BusError::Send {
            service: self.name.clone(),
            reason: e,
        };
        if let Some(largest) = self.largest_message.filter(|&l| self.buffer.len() > l) {
            return Err(error(format!(
                "a message of {} bytes does not fit the {largest} bytes this publisher was sized for",
                self.buffer.len()
            )));
        }
        let sample = self
            .inner
            .loan_slice_uninit(self.buffer.len())
            .map_err(|e| error(format!("{e:?}")))?;
        let sample = sample.write_from_slice(&self.buffer);
        sample.send().map_err(|e| error(format!("{e:?}")))?;
        Ok(())
    }

    /// A thread that rings this publisher's bell on request ([`Ringer`]); `None` on a topic
    /// without wake-ups or with shards (whose rings announce their shard).
    pub fn ringer(&self) -> Result<Option<Ringer>, BusError> {
        let Some((bell, None)) = &self.notifier else {
            return Ok(None);
        };
        let bell = bell.reopen().map_err(|e| BusError::Send {
            service: self.name.clone(),
            reason: format!("its bell: {e}"),
        })?;
        Ringer::spawn(bell, &self.name).map(Some)
    }

    /// Connects subscribers that appeared since the last send, delivering the history to them.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.inner.update_connections().map_err(|e| BusError::Send {
            service: self.name.clone(),
            reason: format!("{e:?}"),
        })
    }
}

/// Receives `msgs` messages, from one service or from every shard of a sharded topic.
#[derive(Debug)]
pub struct Subscriber {
    /// One per shard (just one for a topic that is not sharded), with the event id its rings
    /// announce.
    shards: Vec<(Option<usize>, IpcSubscriber)>,
    pub(crate) name: String,
    /// Woken by the publishers of a waking topic ([`Bus::wait_for_message`]).
    pub(crate) listener: Option<BellListener>,
    /// Which shards may hold messages. On a waking sharded topic a shard leaves when a receive
    /// finds it empty and comes back with its next wake-up, so a receive looks only where a
    /// message was announced; all of them at first, and always on other topics.
    pending: RefCell<Vec<bool>>,
    /// The shard a receive looks at first: the one that last had a message.
    next: Cell<usize>,
    /// A wait has collected the wake-ups since a receive last found every announced shard empty.
    pub(crate) collected: Cell<bool>,
    /// On a waking topic of one service: the bell's ring count up to which every rung message
    /// has been received (or was never going to be: sent before this subscriber connected, or
    /// dropped on overflow). Until the bell rings again nothing new can be there (a publisher
    /// rings after its send), so a receive returns at once without asking iceoryx2, whose
    /// empty receive is two locks and a look at every connection, in memory other processes
    /// write (HISTORY.md 3.11). Set by a receive that finds the queue empty (to the count
    /// read before it), and advanced by one per message received where every message is rung
    /// once ([`Subscriber::counts_receipts`]). `None` until the first empty receive.
    consumed_rings: Cell<Option<u32>>,
    /// Whether each message received stands for one ring: on a topic without history. A
    /// history sample reaches a late subscriber without a ring of its own, so on the control
    /// topic only an empty receive says how far the rings are consumed.
    counts_receipts: bool,
}

/// One received payload: a decoded message, or the reason it was dropped.
pub type Received<T> = Result<T, DecodeError>;

impl Subscriber {
    /// The next message, if any. A payload that does not decode is returned as `Some(Err(..))`
    /// so the caller can count it and go on; it is never a reason to stop.
    pub fn receive<T: DeserializeOwned + Validate>(&self) -> Result<Option<Received<T>>, BusError> {
        Ok(self.receive_payload()?.map(|payload| payload.decode()))
    }

    /// The next message's bytes, if any, still in shared memory: for a message type that reads
    /// them in place ([`Payload::decode`]). On a sharded waking topic, a message sent after the
    /// caller's last wait may be seen only after its next wait (which that message's wake-up
    /// ends at once) or, if the caller only polls, by the receive after next.
    pub fn receive_payload(&self) -> Result<Option<Payload>, BusError> {
        if let Some(listener) = self.listener.as_ref().filter(|_| self.shards.len() == 1) {
            return self.receive_after_rings(listener);
        }
        if let Some(payload) = self.receive_pending()? {
            return Ok(Some(payload));
        }
        // Every shard that was announced is empty. Wake-ups that came since are collected by
        // the caller's next wait; if it did not wait since the last time (it sleeps or polls
        // instead), collect them here, so that no message is missed whatever the caller does.
        let Some(listener) = self
            .listener
            .as_ref()
            .filter(|_| self.tracks_announcements())
        else {
            return Ok(None);
        };
        if self.collected.replace(false) {
            return Ok(None);
        }
        // A look, not a wait: the rings seen here do not end the caller's next wait, as their
        // shards are marked now.
        listener.wait(Duration::ZERO);
        self.collect_announcements(listener);
        self.receive_pending()
    }

    /// A receive on a waking topic of one service, which asks iceoryx2 only if rings came that
    /// were not yet consumed (see [`Subscriber::consumed_rings`]): a drain that received each
    /// rung message ends without an empty receive. Messages of one publisher arrive in the
    /// order they were sent, and so rung. A publisher killed between its send and its ring
    /// leaves a message that can stand for the next ring: a message is then seen one ring late.
    fn receive_after_rings(&self, listener: &BellListener) -> Result<Option<Payload>, BusError> {
        // Read before the receive: a message rung after this read is looked for next time.
        let rings = listener.rings();
        let consumed = self.consumed_rings.get();
        if consumed == Some(rings) {
            return Ok(None);
        }
        let received = self.receive_pending()?;
        match received {
            None => self.consumed_rings.set(Some(rings)),
            Some(_) if self.counts_receipts => {
                self.consumed_rings.set(consumed.map(|c| c.wrapping_add(1)));
            }
            Some(_) => {}
        }
        Ok(received)
    }

    /// The next message from a shard that may hold one (see [`Subscriber::pending`]).
    fn receive_pending(&self) -> Result<Option<Payload>, BusError> {
        let count = self.shards.len();
        let tracked = self.tracks_announcements();
        let mut pending = self.pending.borrow_mut();
        for step in 0..count {
            let index = (self.next.get() + step) % count;
            if !pending[index] {
                continue;
            }
            let received = self.shards[index]
                .1
                .receive()
                .map_err(|e| BusError::Receive {
                    service: self.name.clone(),
                    reason: format!("{e:?}"),
                })?;
            match received {
                Some(sample) => {
                    self.next.set(index);
                    return Ok(Some(Payload(sample)));
                }
                None => pending[index] = !tracked,
            }
        }
        Ok(None)
    }

    /// Subscribes to every service of `handles`, the shards of one topic, with one listener
    /// for their shared wake-ups.
    pub fn over(handles: &[ServiceHandle]) -> Result<Self, BusError> {
        let first = handles.first().ok_or_else(|| BusError::Service {
            service: "(none)".into(),
            reason: "a subscriber needs at least one service".into(),
        })?;
        let shards = handles
            .iter()
            .map(|handle| Ok((handle.event_id(), handle.subscribe()?)))
            .collect::<Result<Vec<_>, BusError>>()?;
        let name = match (handles.len(), first.name.rsplit_once('/')) {
            (1, _) | (_, None) => first.name.clone(),
            (_, Some((family, _))) => format!("{family}/*"),
        };
        Ok(Self {
            pending: RefCell::new(vec![true; shards.len()]),
            next: Cell::new(0),
            collected: Cell::new(false),
            consumed_rings: Cell::new(None),
            counts_receipts: first.service.static_config().history_size() == 0,
            shards,
            name,
            listener: first.listener()?,
        })
    }

    /// Connects to the publishers that appeared since the last receive, without receiving
    /// (a receive does it too): before a run ticks, so that its first tick does not make every
    /// connection of the fleet at once.
    pub fn update_connections(&self) -> Result<(), BusError> {
        for (_, shard) in &self.shards {
            shard.update_connections().map_err(|e| BusError::Receive {
                service: self.name.clone(),
                reason: format!("connecting: {e:?}"),
            })?;
        }
        Ok(())
    }

    /// Whether a receive looks only at announced shards (see [`Subscriber::pending`]).
    fn tracks_announcements(&self) -> bool {
        self.shards.len() > 1 && self.listener.is_some()
    }

    /// Marks the shards whose rings `listener` (this subscriber's) announced since the last
    /// time as pending.
    pub(crate) fn collect_announcements(&self, listener: &BellListener) {
        if self.tracks_announcements() {
            let mut pending = self.pending.borrow_mut();
            listener.collect(|event_id| {
                if let Some(index) = self.shards.iter().position(|(id, _)| *id == Some(event_id)) {
                    pending[index] = true;
                }
            });
        }
    }
}

/// A received message, held in shared memory until dropped.
#[derive(Debug)]
pub struct Payload(IpcSample);

impl Payload {
    /// Decodes the message; a type that borrows (a view) reads the shared memory in place.
    pub fn decode<'a, T: Deserialize<'a> + Validate>(&'a self) -> Received<T> {
        msgs::decode(self.0.payload())
    }

    /// Reads the message's first fields only ([`msgs::peek`]).
    pub fn peek<'a, T: Deserialize<'a>>(&'a self) -> Received<T> {
        msgs::peek(self.0.payload())
    }
}

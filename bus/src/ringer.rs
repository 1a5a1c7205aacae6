//! A bell rung from a thread of its own, so that waking many sleepers does not hold up the
//! thread that published.
//!
//! A ring wakes every sleeper of the bell inside one `futex` call, one after the other, and the
//! ones woken first run meanwhile: with a thousand agents asleep on the real-time plant's tick,
//! the plant's own ring took up to ~120 ms in a run's first ticks, during which it could
//! neither take answers nor keep its next instant (docs/REALTIME.md "Priorities"). The plant
//! publishes, hands the ring to its [`Ringer`] and goes on; the ringer says when each ring
//! returned.

use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

use crate::bell::Bell;
use crate::BusError;

/// The ringer's thread and what it last did.
#[derive(Debug)]
pub struct Ringer {
    requests: Option<Sender<u64>>,
    /// The last ring that returned: its request's tag and the host's monotonic clock then.
    rung: Arc<Mutex<Option<(u64, u64)>>>,
    thread: Option<JoinHandle<()>>,
}

impl Ringer {
    pub(crate) fn spawn(bell: Bell, topic: &str) -> Result<Self, BusError> {
        // Every request is a ring of its own (a receiver counts one per message sent); those
        // that come during a ring are rung together after it.
        let (requests, pending) = mpsc::channel();
        let rung = Arc::new(Mutex::new(None));
        let done = Arc::clone(&rung);
        let thread = std::thread::Builder::new()
            .name("ringer".into())
            .spawn(move || ring_on_request(&bell, &pending, &done))
            .map_err(|e| BusError::Send {
                service: topic.to_string(),
                reason: format!("starting its ringer: {e}"),
            })?;
        Ok(Self {
            requests: Some(requests),
            rung,
            thread: Some(thread),
        })
    }

    /// Asks for a ring, tagged `tag` (the plant's tick); returns at once.
    pub fn ring(&self, tag: u64) {
        let sent = self.requests.as_ref().map(|requests| requests.send(tag));
        if !matches!(sent, Some(Ok(()))) {
            tracing::warn!("the ringer thread is gone; its sleepers wake at their timeouts");
        }
    }

    /// When the ring tagged `tag` (or a later one) returned, on the host's monotonic clock.
    pub fn rung_ns(&self, tag: u64) -> Option<u64> {
        let rung = *self.rung.lock().unwrap_or_else(PoisonError::into_inner);
        rung.filter(|(last, _)| *last >= tag).map(|(_, ns)| ns)
    }
}

fn ring_on_request(bell: &Bell, pending: &Receiver<u64>, rung: &Mutex<Option<(u64, u64)>>) {
    while let Ok(first) = pending.recv() {
        let (mut tag, mut times) = (first, 1u32);
        while let Ok(next) = pending.try_recv() {
            (tag, times) = (next, times.saturating_add(1));
        }
        if let Err(error) = bell.ring_times(times, None) {
            tracing::warn!(%error, "ringing failed");
        }
        *rung.lock().unwrap_or_else(PoisonError::into_inner) =
            Some((tag, crate::clock::monotonic_ns()));
    }
}

impl Drop for Ringer {
    fn drop(&mut self) {
        // Closing the channel ends the thread after the ring in progress.
        drop(self.requests.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

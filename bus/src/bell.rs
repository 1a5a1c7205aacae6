//! Doorbells: the wake-ups of the waking topics, one futex word in a shared-memory file.
//!
//! iceoryx2's event service sends one Unix datagram per listener: the plant's tick wake-up
//! was a hundred `sendto`s a tick in a 100-agent fleet, each waking its agent on its own, and
//! every agent's wait was a socket receive with `fcntl`s around it (HISTORY.md 3.9). A bell
//! is rung with an atomic increment and at most one `futex` wake for all its sleepers, and
//! waited on with `futex` waits, whose timeouts are as precise as the kernel's timers.
//!
//! A bell lives in `/dev/shm`, named after its topic (`Topic::bell_name`) under the
//! process's prefix. Whoever creates the topic's service creates the bell and removes its file when
//! dropped; processes already mapping it keep it until they unmap (Unix semantics). The
//! creator holds a shared lock on the file for as long as it lives, which the kernel releases
//! however it dies: [`remove_stale_bells`] removes the bells nobody holds (a killed
//! coordinator's).

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use memmap2::MmapMut;

/// The event ids a bell can announce apart: every shard a `u16` vessel id can fall in.
const ANNOUNCED_WORDS: usize =
    (u16::MAX as usize / crate::topic::SHARD_VESSELS as usize + 1).div_ceil(u64::BITS as usize);
/// The directory of the bells: shared memory on Linux.
const BELL_DIR: &str = "/dev/shm";
const BELL_SUFFIX: &str = ".bell";
/// The layout's version, written last by the creator: a process never waits on a bell of
/// another layout or one not yet set up.
const BELL_MAGIC: u64 = 0x646d_7063_6265_6c01; // "dmpcbel" and version 1

/// What the bell's file holds.
#[repr(C)]
struct BellState {
    magic: AtomicU64,
    /// The futex word: how often the bell rang (wrapping).
    rings: AtomicU32,
    /// Processes that are about to sleep or sleeping on `rings`: a ring with none makes no
    /// system call. A process killed in its wait leaves its count, which only costs wake-ups.
    sleepers: AtomicU32,
    /// Which event ids rang since the bell's one collecting listener last looked (a sharded
    /// topic's wake-ups carry their shard's number).
    announced: [AtomicU64; ANNOUNCED_WORDS],
}

const BELL_BYTES: u64 = std::mem::size_of::<BellState>() as u64;

#[derive(Debug, thiserror::Error)]
pub enum BellError {
    #[error("bell {path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("event id {0} is past every shard a vessel id can be in")]
    EventId(usize),
}

/// One process's mapping of a bell.
#[derive(Debug)]
pub struct Bell {
    map: MmapMut,
    /// Kept open: the creator's lock lives as long as it ([`remove_stale_bells`]).
    _file: File,
    path: PathBuf,
    /// This process created the bell: its drop removes the file.
    owner: bool,
}

/// How a wait on a bell ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rang {
    /// The bell rang since the listener last looked.
    Yes,
    /// The timeout passed first.
    TimedOut,
    /// A signal interrupted the wait.
    Interrupted,
}

impl Bell {
    /// The file of the bell of the event service `wake_service` under `prefix`.
    pub fn path(prefix: &str, wake_service: &str) -> PathBuf {
        Path::new(BELL_DIR).join(format!(
            "{prefix}{}{BELL_SUFFIX}",
            wake_service.replace('/', ".")
        ))
    }

    /// Creates the bell at `path`, or opens it if this process or a stale run made it (every
    /// state a bell can be in is a valid one to start from: a wrong count of sleepers costs
    /// only system calls, a stale announcement only a look).
    pub fn create(path: PathBuf) -> Result<Self, BellError> {
        use std::os::unix::fs::OpenOptionsExt;
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            // Only the run's own user rings or sleeps on it.
            .mode(0o600)
            .open(&path)
            // Shared: the shards of a topic each hold one on the same bell.
            .and_then(|file| file.lock_shared().map(|()| file))
            .and_then(|file| file.set_len(BELL_BYTES).map(|()| file))
            .map_err(|e| file_error(&path, e))?;
        let bell = Self::map(file, path, true)?;
        bell.state().magic.store(BELL_MAGIC, Ordering::Release);
        Ok(bell)
    }

    /// Opens the bell at `path`, which its creator has set up.
    pub fn open(path: PathBuf) -> Result<Self, BellError> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| file_error(&path, e))?;
        let bell = Self::map(file, path, false)?;
        if bell.state().magic.load(Ordering::Acquire) != BELL_MAGIC {
            return Err(BellError::File {
                path: bell.path.clone(),
                reason: "not a bell of this layout (or not yet set up)".into(),
            });
        }
        Ok(bell)
    }

    fn map(file: File, path: PathBuf, owner: bool) -> Result<Self, BellError> {
        let length = file.metadata().map_err(|e| file_error(&path, e))?.len();
        if length != BELL_BYTES {
            return Err(BellError::File {
                path,
                reason: format!("{length} bytes, a bell has {BELL_BYTES}"),
            });
        }
        // SAFETY: the mapping is only read and written through atomics, so other processes
        // changing it underneath is what it is for; its length was just checked.
        let map = unsafe { MmapMut::map_mut(&file) }.map_err(|e| file_error(&path, e))?;
        Ok(Self {
            map,
            _file: file,
            path,
            owner,
        })
    }

    fn state(&self) -> &BellState {
        // SAFETY: the mapping is page-aligned and as long as `BellState`, whose fields are
        // atomics valid for any bit pattern (a fresh file is zeros).
        unsafe { &*self.map.as_ptr().cast::<BellState>() }
    }

    /// Rings the bell: every sleeper wakes, and with `announce`, the bell's collecting
    /// listener will see that event id announced (a sharded topic's; the others announce
    /// nothing, which spares every ring a write to the announcements).
    pub fn ring(&self, announce: Option<usize>) -> Result<(), BellError> {
        self.ring_times(1, announce)
    }

    /// `times` rings at once (one per message sent: a receiver counts them, see
    /// `Subscriber::consumed_rings`), waking the sleepers once.
    pub fn ring_times(&self, times: u32, announce: Option<usize>) -> Result<(), BellError> {
        let state = self.state();
        if let Some(event_id) = announce {
            let word = state
                .announced
                .get(event_id / u64::BITS as usize)
                .ok_or(BellError::EventId(event_id))?;
            word.fetch_or(1 << (event_id % u64::BITS as usize), Ordering::Release);
        }
        // SeqCst with the sleepers' count: a sleeper counted itself before its futex wait
        // looks at `rings`, so either it sees this ring or this ring sees it.
        state.rings.fetch_add(times, Ordering::SeqCst);
        if state.sleepers.load(Ordering::SeqCst) > 0 {
            futex_wake_all(&state.rings);
        }
        Ok(())
    }

    /// Another mapping of the same bell, for another thread of this process.
    pub fn reopen(&self) -> Result<Self, BellError> {
        Self::open(self.path.clone())
    }

    /// A listener that sees the rings from now on.
    pub fn listener(self) -> BellListener {
        let seen = self.state().rings.load(Ordering::Acquire);
        BellListener {
            bell: self,
            seen: std::cell::Cell::new(seen),
        }
    }
}

impl Drop for Bell {
    fn drop(&mut self) {
        if self.owner {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn file_error(path: &Path, error: std::io::Error) -> BellError {
    BellError::File {
        path: path.to_path_buf(),
        reason: error.to_string(),
    }
}

/// Waits on a bell.
#[derive(Debug)]
pub struct BellListener {
    bell: Bell,
    /// The ring count this listener last saw.
    seen: std::cell::Cell<u32>,
}

impl BellListener {
    /// How often the bell has rang so far (wrapping). Everything sent before a ring counted
    /// here is visible to the caller: a publisher rings after its send.
    pub fn rings(&self) -> u32 {
        self.bell.state().rings.load(Ordering::Acquire)
    }

    /// Waits until the bell has rung since the last wait (at once if it has), at most
    /// `timeout` (a zero timeout only looks).
    pub fn wait(&self, timeout: Duration) -> Rang {
        let state = self.bell.state();
        // The clock is read only once a wait is needed, and then once per wake-up: a ring
        // that is already there (most of the plant's waits) costs one atomic load.
        let mut deadline = None;
        loop {
            let rings = state.rings.load(Ordering::Acquire);
            if rings != self.seen.get() {
                self.seen.set(rings);
                return Rang::Yes;
            }
            let left = match deadline {
                None => {
                    deadline = Some(Instant::now() + timeout);
                    timeout
                }
                Some(deadline) => deadline.saturating_duration_since(Instant::now()),
            };
            if left.is_zero() {
                return Rang::TimedOut;
            }
            state.sleepers.fetch_add(1, Ordering::SeqCst);
            let slept = futex_wait(&state.rings, rings, left);
            state.sleepers.fetch_sub(1, Ordering::SeqCst);
            if slept == Slept::Interrupted {
                return Rang::Interrupted;
            }
        }
    }

    /// Calls `announced` with every event id rung since the last call, and clears them. Only
    /// for a bell with one listener (the shards' answers have one: the plant).
    pub fn collect(&self, mut announced: impl FnMut(usize)) {
        for (index, word) in self.bell.state().announced.iter().enumerate() {
            if word.load(Ordering::Relaxed) == 0 {
                continue;
            }
            let mut bits = word.swap(0, Ordering::Acquire);
            while bits != 0 {
                announced(index * u64::BITS as usize + bits.trailing_zeros() as usize);
                bits &= bits - 1;
            }
        }
    }
}

/// Removes the bells under `prefix` whose creator is gone (it was killed before its drop
/// removed them): those whose file nobody holds a lock on. Returns how many were removed. A
/// bell is locked right after its file is made, so only a bell made in that instant, in the
/// same prefix, could be taken for a stale one.
pub fn remove_stale_bells(prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(BELL_DIR) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !(name.starts_with(prefix) && name.ends_with(BELL_SUFFIX)) {
            continue;
        }
        if !held(&entry.path()) && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Whether the bell at `path` is held: its creator lives (it holds a lock on the file for as
/// long as it does). One `flock`, where asking iceoryx2 whether a process lives reads every
/// node's details file of the fleet. A bell that is gone is not held.
pub fn held(path: &Path) -> bool {
    let Ok(file) = File::open(path) else {
        return false;
    };
    match file.try_lock() {
        // The lock goes with `file`, at once.
        Ok(()) => false,
        Err(std::fs::TryLockError::WouldBlock) => true,
        // A lock that cannot be asked about: assume the creator lives, as before the look.
        Err(std::fs::TryLockError::Error(_)) => true,
    }
}

#[derive(Debug, PartialEq, Eq)]
enum Slept {
    /// Woken, timed out, or the word had already changed: the caller looks again.
    Done,
    Interrupted,
}

/// Sleeps while `word` holds `expected`, at most `timeout`. Not the private futex operation:
/// the word is shared between processes.
fn futex_wait(word: &AtomicU32, expected: u32, timeout: Duration) -> Slept {
    let timeout = libc::timespec {
        tv_sec: timeout.as_secs().try_into().unwrap_or(libc::time_t::MAX),
        tv_nsec: timeout.subsec_nanos().into(),
    };
    // SAFETY: `word` is a live, aligned u32; the timeout outlives the call.
    let result = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            expected,
            &timeout as *const libc::timespec,
        )
    };
    if result == -1 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EINTR) {
        Slept::Interrupted
    } else {
        Slept::Done
    }
}

fn futex_wake_all(word: &AtomicU32) {
    // SAFETY: `word` is a live, aligned u32. A failed wake cannot be acted on: the sleepers'
    // timeouts bound how long a lost wake-up delays them.
    unsafe {
        libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAKE, i32::MAX);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bell file of this test process only, removed with the bell.
    fn test_bell(name: &str) -> Bell {
        let path = Bell::path(&format!("belltest{}_", std::process::id()), name);
        Bell::create(path).expect("creates the bell")
    }

    #[test]
    fn a_ring_before_the_wait_ends_it_at_once_and_only_once() {
        let bell = test_bell("once");
        let listener = Bell::open(bell.path.clone()).expect("opens").listener();
        bell.ring(Some(0)).expect("rings");
        bell.ring(Some(0)).expect("rings");
        assert_eq!(listener.wait(Duration::from_secs(30)), Rang::Yes);
        assert_eq!(listener.wait(Duration::ZERO), Rang::TimedOut);
        assert_eq!(listener.wait(Duration::from_millis(1)), Rang::TimedOut);
    }

    #[test]
    fn a_listener_sees_only_the_rings_after_it_was_made() {
        let bell = test_bell("later");
        bell.ring(Some(0)).expect("rings");
        let listener = Bell::open(bell.path.clone()).expect("opens").listener();
        assert_eq!(listener.wait(Duration::ZERO), Rang::TimedOut);
    }

    #[test]
    fn a_ring_wakes_a_sleeper_in_another_thread() {
        let bell = test_bell("sleeper");
        let path = bell.path.clone();
        let sleeper = std::thread::spawn(move || {
            let listener = Bell::open(path).expect("opens").listener();
            let start = Instant::now();
            let rang = listener.wait(Duration::from_secs(60));
            (rang, start.elapsed())
        });
        // Ring until the sleeper is out: a ring before its listener existed is not its.
        while !sleeper.is_finished() {
            bell.ring(Some(0)).expect("rings");
            std::thread::sleep(Duration::from_millis(5));
        }
        let (rang, slept) = sleeper.join().expect("no panic");
        assert_eq!(rang, Rang::Yes);
        // Not a timing test: a lost wake-up would only end with the minute's timeout (the
        // rings since are then seen), a kept one within milliseconds.
        assert!(slept < Duration::from_secs(30), "woken only by the timeout");
        assert_eq!(bell.state().sleepers.load(Ordering::SeqCst), 0);
    }

    #[test]
    fn collect_announces_each_rung_id_once() {
        let bell = test_bell("ids");
        let listener = Bell::open(bell.path.clone()).expect("opens").listener();
        let last = ANNOUNCED_WORDS * 64 - 1;
        for id in [3, 64, 3, last] {
            bell.ring(Some(id)).expect("rings");
        }
        let mut seen = Vec::new();
        listener.collect(|id| seen.push(id));
        assert_eq!(seen, vec![3, 64, last]);
        seen.clear();
        listener.collect(|id| seen.push(id));
        assert!(seen.is_empty());
        assert!(matches!(
            bell.ring(Some(last + 1)),
            Err(BellError::EventId(_))
        ));
    }

    #[test]
    fn a_plain_ring_counts_and_announces_nothing() {
        let bell = test_bell("plain");
        let listener = Bell::open(bell.path.clone()).expect("opens").listener();
        let before = listener.rings();
        bell.ring(None).expect("rings");
        assert_eq!(listener.rings(), before.wrapping_add(1));
        let mut seen = Vec::new();
        listener.collect(|id| seen.push(id));
        assert!(seen.is_empty(), "announced {seen:?}");
        assert_eq!(listener.wait(Duration::ZERO), Rang::Yes);
    }

    #[test]
    fn what_is_not_a_bell_does_not_open() {
        let missing = Bell::path("belltest_missing_", "nothing");
        let error = Bell::open(missing.clone()).expect_err("no such file");
        assert!(error.to_string().contains(&missing.display().to_string()));
        let bell = test_bell("short");
        std::fs::write(&bell.path, [0u8; 8]).expect("overwrites");
        let error = Bell::open(bell.path.clone()).expect_err("too short");
        assert!(error.to_string().contains("bytes"), "{error}");
        std::fs::write(&bell.path, vec![0u8; BELL_BYTES as usize]).expect("overwrites");
        let error = Bell::open(bell.path.clone()).expect_err("never set up");
        assert!(error.to_string().contains("layout"), "{error}");
    }

    #[test]
    fn only_the_bells_nobody_holds_are_stale() {
        let prefix = format!("belltest{}_stale_", std::process::id());
        let held = Bell::create(Bell::path(&prefix, "held")).expect("creates");
        let second_shard = Bell::create(held.path.clone()).expect("opens what it made");
        let opened = Bell::open(held.path.clone()).expect("opens");
        // What a killed creator leaves: the file, its lock gone with its descriptors.
        let left = Bell::path(&prefix, "left");
        std::fs::copy(&held.path, &left).expect("copies");
        assert!(super::held(&held.path));
        assert!(!super::held(&left));
        assert_eq!(remove_stale_bells(&prefix), 1);
        assert!(held.path.exists());
        assert!(!left.exists());
        drop((held, opened));
        assert!(
            !second_shard.path.exists(),
            "the first drop removes the file"
        );
    }
}

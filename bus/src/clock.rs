//! The host's monotonic clock as a number: a process stamps a message with it, and another
//! process of the same host turns the stamp back into an [`Instant`] of its own.
//!
//! `std::time::Instant` is `CLOCK_MONOTONIC` on Linux (its documentation's table of system
//! calls), one clock for every process of a host, so a stamp read here and the receiver's
//! `Instant::now()` measure the same time line.

use std::time::{Duration, Instant};

use msgs::clock::CpuTime;
use nix::sys::resource::{getrusage, UsageWho};
use nix::sys::time::TimeVal;
use nix::time::{clock_gettime, ClockId};

/// Nanoseconds on the host's monotonic clock.
pub fn monotonic_ns() -> u64 {
    // CLOCK_MONOTONIC always exists on Linux; `Instant::now` relies on it too.
    clock_gettime(ClockId::CLOCK_MONOTONIC).map_or(0, |now| {
        let seconds = u64::try_from(now.tv_sec()).unwrap_or(0);
        let nanos = u64::try_from(now.tv_nsec()).unwrap_or(0);
        seconds.saturating_mul(1_000_000_000).saturating_add(nanos)
    })
}

/// The stamp of `instant` (one in the past or the future alike).
pub fn ns_of(instant: Instant) -> u64 {
    let now = Instant::now();
    let now_ns = monotonic_ns();
    match instant.checked_duration_since(now) {
        Some(ahead) => now_ns.saturating_add(u64::try_from(ahead.as_nanos()).unwrap_or(u64::MAX)),
        None => {
            now_ns.saturating_sub(u64::try_from((now - instant).as_nanos()).unwrap_or(u64::MAX))
        }
    }
}

/// The instant of stamp `ns`, never later than now: a stamp from the future (another host's
/// clock, or a corrupt one) counts as now.
pub fn instant_of(ns: u64) -> Instant {
    let now = Instant::now();
    let age = Duration::from_nanos(monotonic_ns().saturating_sub(ns));
    now.checked_sub(age).unwrap_or(now)
}

/// The CPU time this process has used so far (zero if the kernel will not say).
pub fn cpu_time() -> CpuTime {
    let micros = |time: TimeVal| {
        let seconds = u64::try_from(time.tv_sec()).unwrap_or(0);
        let micros = u64::try_from(time.tv_usec()).unwrap_or(0);
        seconds.saturating_mul(1_000_000).saturating_add(micros)
    };
    getrusage(UsageWho::RUSAGE_SELF).map_or(CpuTime::default(), |usage| CpuTime {
        user_us: micros(usage.user_time()),
        system_us: micros(usage.system_time()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_comes_back_as_the_instant_it_was_taken() {
        let before = Instant::now();
        let stamp = monotonic_ns();
        let after = Instant::now();
        std::thread::sleep(Duration::from_millis(5));
        let back = instant_of(stamp);
        // The two readings of the clock are a few microseconds apart at most.
        let slack = Duration::from_micros(500);
        assert!(
            back + slack >= before && back <= after + slack,
            "{back:?} outside {before:?}..{after:?}"
        );
    }

    #[test]
    fn an_instant_and_its_stamp_go_back_and_forth() {
        let past = Instant::now() - Duration::from_millis(30);
        let future = Instant::now() + Duration::from_millis(30);
        let slack = Duration::from_micros(500);
        let back = instant_of(ns_of(past));
        assert!(back + slack >= past && back <= past + slack);
        // A future stamp comes back as now (see `instant_of`), but its number is ahead.
        assert!(ns_of(future) > monotonic_ns() + 20_000_000);
    }

    #[test]
    fn cpu_time_counts_work_done() {
        let before = cpu_time();
        let mut x = 1u64;
        let started = Instant::now();
        while started.elapsed() < Duration::from_millis(30) {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        assert!(cpu_time().total_us() > before.total_us());
    }

    #[test]
    fn a_stamp_from_the_future_is_now_and_an_ancient_one_does_not_panic() {
        let now = Instant::now();
        let future = instant_of(monotonic_ns() + 60_000_000_000);
        assert!(future >= now && future <= Instant::now());
        let _ = instant_of(0);
    }
}

//! The seeded soak: a consensus fleet (Chapter 4 Example 1, five agents) run for many ticks
//! with a random fault every 50-200 ticks (kill then restart, stall, delay, drop, on a random
//! agent, drawn from a seeded stream). It must complete without a deadlock or a panic, recover
//! from every fault, and keep the memory of its processes flat.
//!
//! Cost: the fast test runs 1 000 ticks (a few seconds); the full soak of 10 000 ticks (10 s
//! on a quiet machine, a minute on a loaded one) is ignored by default:
//! `cargo test --release -p fleet-tests --test soak -- --ignored`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use fleet_tests::{
    assert_no_leftovers, csv, logs, run_path_completed, unique_prefix, variant, Scratch,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `[[fault]]` entries for `ticks` ticks: one fault (a kill is followed by its restart) every
/// 50-200 ticks, each over before the next one starts.
fn random_faults(ticks: u64, seed: u64) -> (String, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut toml = String::new();
    let mut count = 0;
    let mut tick = rng.random_range(50..=200);
    let mut push = |toml: &mut String, kind: &str, agent: u8, tick: u64, extra: &str| {
        let _ = writeln!(
            toml,
            "[[fault]]\nkind = {kind:?}\nagent = {agent}\nat_tick = {tick}\n{extra}"
        );
        count += 1;
    };
    while tick + 60 < ticks {
        let agent = rng.random_range(1..=5u8);
        let kind = rng.random_range(0..4);
        let span = match kind {
            0 => {
                let down = rng.random_range(5..=40);
                push(&mut toml, "kill", agent, tick, "");
                push(&mut toml, "restart", agent, tick + down, "");
                down
            }
            3 => {
                // In lockstep a stall lasts until the fleet has run on `for_s` (ticks of 1 s).
                let span = rng.random_range(5..=30);
                push(
                    &mut toml,
                    "stall",
                    agent,
                    tick,
                    &format!("for_s = {span}.0"),
                );
                span + 5
            }
            1 => {
                let (extra, span) = (rng.random_range(1..=5), rng.random_range(5..=30));
                push(
                    &mut toml,
                    "delay",
                    agent,
                    tick,
                    &format!("for_s = {span}.0\nextra_delay_ticks = {extra}"),
                );
                span
            }
            _ => {
                let (fraction, span) = (rng.random_range(0.2..=1.0), rng.random_range(5..=30));
                push(
                    &mut toml,
                    "drop",
                    agent,
                    tick,
                    &format!("for_s = {span}.0\nfraction = {fraction:.3}"),
                );
                span
            }
        };
        tick += span.max(1) + rng.random_range(50..=200);
    }
    (toml, count)
}

/// Peak resident memory of each process that lived for at least eight samples, in its second
/// quarter (after warming up) and its last quarter (memory.csv, sampled once a second).
/// Only samples taken while the plant ran count: after it, the coordinator builds the results
/// files and figures in memory, which is its job and not a leak.
fn memory_quarters(out: &Path) -> BTreeMap<String, (u64, u64)> {
    let rows = csv(&out.join("memory.csv"));
    let time = |row: &BTreeMap<String, String>| row["time_s"].parse::<f64>().expect("time");
    let plant_end = rows
        .iter()
        .filter(|r| r["process"] == "plant")
        .map(time)
        .fold(0.0, f64::max);
    let mut by_pid: BTreeMap<(String, String), Vec<u64>> = BTreeMap::new();
    for row in rows.iter().filter(|r| time(r) <= plant_end) {
        by_pid
            .entry((row["process"].clone(), row["pid"].clone()))
            .or_default()
            .push(row["rss_kb"].parse().expect("rss"));
    }
    by_pid
        .into_iter()
        .filter(|(_, samples)| samples.len() >= 8)
        .map(|((process, pid), samples)| {
            let quarter = samples.len() / 4;
            let peak = |s: &[u64]| s.iter().copied().max().unwrap_or(0);
            let second = peak(&samples[quarter..2 * quarter]);
            let last = peak(&samples[samples.len() - quarter..]);
            (format!("{process} (pid {pid})"), (second, last))
        })
        .collect()
}

fn soak(ticks: u64, seed: u64) {
    let prefix = unique_prefix("soak");
    let scratch = Scratch::new("soak");
    let (faults, count) = random_faults(ticks, seed);
    let extra = format!("duration_ticks = {ticks}\n\n[clock]\ntick_deadline_ms = 200\n\n{faults}");
    let path = variant(&scratch, "ch4-ex1-proposed", "ch4-soak", &extra);
    let (summary, out) = run_path_completed(&path, &prefix, scratch.path.join("out"));
    let recorded = summary["faults"].as_array().expect("faults");
    let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
    for fault in recorded {
        *kinds
            .entry(fault["kind"].as_str().unwrap_or("?").to_string())
            .or_default() += 1;
    }
    eprintln!(
        "soak of {ticks} ticks: {count} faults {kinds:?}; events {}",
        summary["events"]
    );
    assert_eq!(recorded.len(), count, "every scripted fault is recorded");
    for fault in recorded {
        assert!(
            fault["applied"] == true && fault["recovered_tick"].is_u64(),
            "fault not recovered: {fault}"
        );
    }
    let text = logs(&out);
    assert!(!text.contains("panicked"), "a process panicked:\n{text}");
    // Resident memory, peak of the last quarter against the second: agents and the plant hold
    // nothing that grows with the run (10 % + 1 MB of allowance for the allocator); the
    // coordinator keeps every tick's record until it writes the results, measured at about
    // 2 kB a tick for five vessels (docs/ROBUSTNESS.md), allowed 3 kB a tick.
    for (process, (second, last)) in memory_quarters(&out) {
        eprintln!("resident memory of {process}: {second} kB -> {last} kB");
        let allowed = if process.starts_with("coordinator") {
            second + ticks * 3
        } else {
            second + second / 10 + 1024
        };
        assert!(last <= allowed, "{process}: {second} kB -> {last} kB");
    }
    let ratio = summary["controller"]["metrics"]["disagreement_ratio_final"]
        .as_f64()
        .expect("ratio");
    assert!(ratio <= 1e-3, "D(T)/D(0) = {ratio} after the faults");
    assert_no_leftovers(&prefix);
}

#[test]
fn a_thousand_ticks_with_a_random_fault_every_50_to_200_ticks() {
    soak(1_000, 1);
}

#[test]
#[ignore = "the full soak: 10-60 s; run with --ignored"]
fn ten_thousand_ticks_with_a_random_fault_every_50_to_200_ticks() {
    soak(10_000, 2);
}

//! What the bus's test binaries share: a shared-memory prefix of their own, and its removal.

use bus::{FleetSizing, PREFIX_ENV};

/// Sets this process's iceoryx2 prefix to one no other process uses. Each test binary has only
/// one test, so setting the variable cannot race another thread.
pub fn isolated_prefix(tag: &str) -> String {
    let prefix = format!("{tag}{}_", std::process::id());
    std::env::set_var(PREFIX_ENV, &prefix);
    prefix
}

/// Removes what the prefix leaves once every node is gone: the configuration file and
/// iceoryx2's node counter (kept by design; the prefix is the test's own).
pub fn remove_prefix_files(prefix: &str) {
    let _ = std::fs::remove_file(std::env::temp_dir().join(format!("{prefix}iceoryx2.toml")));
    for entry in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        let name = entry.file_name().to_string_lossy().to_string();
        if name.starts_with(prefix) && name.ends_with(".global_mgmt") {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// A fleet of two vessels, one neighbour each: enough for one publisher and its subscriber.
#[allow(dead_code)] // Not every test binary uses it.
pub fn two_vessels() -> FleetSizing {
    FleetSizing {
        vessels: 2,
        max_degree: 1,
    }
}

/// Every trajectory `subscriber` has, by the tick it was sent at.
#[allow(dead_code)] // Not every test binary uses it.
pub fn sent_ticks(subscriber: &bus::Subscriber) -> Vec<u64> {
    let mut ticks = Vec::new();
    while let Some(message) = subscriber
        .receive::<msgs::agent_to_agent::Trajectory>()
        .expect("receive")
    {
        ticks.push(message.expect("valid message").sent_tick);
    }
    ticks
}

/// A one-state trajectory of the first vessel whose state is its tick.
#[allow(dead_code)] // Not every test binary uses it.
pub fn trajectory(sent_tick: u64) -> msgs::agent_to_agent::Trajectory {
    msgs::agent_to_agent::Trajectory {
        sender: msgs::VesselId::FIRST,
        sent_tick,
        published_ns: 0,
        state_dim: 1,
        states: vec![sent_tick as f64],
    }
}

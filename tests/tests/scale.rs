//! Fleets of 100 and 400 agents (plus plant and coordinator) complete a lockstep run with every
//! message accounted for. The 400-agent one guards the start-up work of issue 7 (before it, such a
//! fleet's start-up grew with the square of its size and overran the plant's start-up limit;
//! at the end, agents waiting for `Collected` starved the coordinator). Cost: about 2.5 s and
//! 7-9 s on two cores once the binaries are built, mostly process start-up; the 400-agent fleet
//! raised the machine's used memory by about 0.8 GB at its peak (`free`, sampled every 0.25 s).

use std::fmt::Write as _;

use fleet_tests::{
    check, leftover_shared_memory, read_summary, remove_domain_counter, run_scenario,
    unique_prefix, Scratch,
};

const TICKS: u64 = 20;

/// A ring of `fleet` Example-2 oscillators with the robust consensus controller.
fn ring_scenario(fleet: u16) -> String {
    let mut text = format!(
        "name = \"scale-ring\"\nseed = 5\nsampling_period_s = 1.0\nduration_ticks = {TICKS}\n\
         [model]\nkind = \"linear_discrete\"\na = [[0.0, 1.0], [-1.15, 0.0]]\nb = [[0.5], [0.5]]\n\
         [input_bound]\ninf_norm = 0.1\n\
         [communication.delay]\nkind = \"uniform\"\nmin_ticks = 1\nmax_ticks = 2\n\
         [controller]\nkind = \"robust_consensus\"\nhorizon = 7\ngain_k = [[0.2748, -0.3148]]\neta = 0.1\n\
         epsilon_squared = 0.96\ncost_weight_p = [[50.0]]\nterminal_weight_s = [[4.4733, 0.8746], [0.8746, 3.3690]]\n"
    );
    for id in 1..=fleet {
        let previous = if id == 1 { fleet } else { id - 1 };
        let next = if id == fleet { 1 } else { id + 1 };
        let phase = f64::from(id) * 0.37;
        let _ = write!(
            text,
            "[[vessel]]\nid = {id}\ninitial_state = [{:.3}, {:.3}]\nneighbours = [{}, {}]\n",
            0.3 * phase.sin(),
            0.3 * phase.cos(),
            previous.min(next),
            previous.max(next)
        );
    }
    text
}

#[test]
fn a_fleet_of_one_hundred_agents_completes_and_loses_no_message() {
    completes_and_loses_no_message(100);
}

#[test]
fn a_fleet_of_four_hundred_agents_completes_and_loses_no_message() {
    completes_and_loses_no_message(400);
}

fn completes_and_loses_no_message(fleet: u16) {
    let prefix = unique_prefix(&format!("scale{fleet}"));
    let scratch = Scratch::new(&format!("scale{fleet}"));
    let path = scratch.path.join("ring.toml");
    std::fs::write(&path, ring_scenario(fleet)).expect("scenario written");
    let out = scratch.path.join("out");
    let output = run_scenario(&prefix, &path, &out);
    check!(
        output.status.success(),
        &out,
        output,
        "{fleet}-agent fleet failed"
    );
    let summary = read_summary(&out);
    assert_eq!(summary["completed"], true);
    assert_eq!(summary["ticks"], TICKS);
    let agents = summary["agents"].as_array().expect("agents");
    assert_eq!(agents.len(), usize::from(fleet));
    assert!(
        agents
            .iter()
            .all(|a| a["triggers"] == TICKS && a["pid"].is_u64()),
        "an agent missed ticks or totals"
    );
    let messages = &summary["messages"];
    assert_eq!(messages["trajectories_sent"], u64::from(fleet) * TICKS);
    assert_eq!(messages["dropped_invalid"], 0);
    let rows = std::fs::read_to_string(out.join("trajectories.csv"))
        .expect("csv")
        .lines()
        .count();
    assert_eq!(
        rows as u64,
        1 + u64::from(fleet) * TICKS,
        "plant log rows missing"
    );
    assert_eq!(summary["events"]["late"], 0);
    let leftovers = leftover_shared_memory(&prefix);
    assert!(
        leftovers.is_empty(),
        "shared memory left behind: {leftovers:?}"
    );
    remove_domain_counter(&prefix);
}

//! Compute budgets per step (`[controller] step_budget_ms`, a vessel's own) under an
//! artificially slowed step (`agent::slowed`): a formation fleet of processes whose every step
//! would take 30 ms returns the kind's documented fallback by a 10 ms budget and counts the
//! misses in `agents.csv`, `summary.json` and the terminal; with a budget above the slowed step
//! nothing is missed; the in-process runner does the same, a vessel's own budget included, and
//! a budget that is kept changes no trajectory (Chapter 4's Example 1). Cost: two 10-tick fleet
//! runs and a few in-process runs.
//!
//! The formation kind solves every step with Clarabel, so a step out of time always returns its
//! fallback; the robust consensus kind answers most of Example 1's steps by exact shortcuts of
//! a few microseconds, which it still takes after the deadline (its README).

use std::time::Duration;

use fleet_tests::{assert_no_leftovers, csv, fleet, read_summary, unique_prefix, Scratch};
use inproc::InProcessFleet;

const SLOW_MS: u64 = 30;
const TICKS: u64 = 10;
/// The formation scenario's vessels.
const AGENTS: u64 = 4;
/// What a loaded two-core machine may add to a step's end (a sleep's overshoot, a wake-up
/// behind other processes). Below the slow-down's excess, so a step that ignored its budget
/// could not pass.
const MARGIN_MS: u64 = 15;

/// The formation kind's four vehicles for `TICKS` ticks, `edit` applied to the file's text.
fn formation(edit: impl Fn(String) -> String) -> String {
    let path = fleet_tests::workspace().join("controllers/formation/scenarios/formation-4.toml");
    let text = std::fs::read_to_string(path).expect("the formation scenario");
    edit(text.replacen(
        "duration_ticks = 120",
        &format!("duration_ticks = {TICKS}"),
        1,
    ))
}

/// `text` with `step_budget_ms = MS` in its `[controller]`.
fn with_budget(text: String, ms: u64) -> String {
    let kind = "kind = \"formation\"\n";
    assert!(text.contains(kind), "the controller's kind line");
    text.replacen(kind, &format!("{kind}step_budget_ms = {ms}\n"), 1)
}

/// Runs the formation fleet with every step slowed by `SLOW_MS` and the fleet budget
/// `budget_ms`; returns the summary, the results folder and `fleet`'s stdout.
fn slowed_run(
    scratch: &Scratch,
    budget_ms: u64,
) -> (serde_json::Value, std::path::PathBuf, String) {
    let name = format!("budget-{budget_ms}");
    let path = scratch.path.join(format!("{name}.toml"));
    std::fs::write(&path, formation(|text| with_budget(text, budget_ms))).expect("written");
    let prefix = unique_prefix("budget");
    let out = scratch.path.join(&name);
    let output = fleet(&prefix)
        .arg("run")
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .env(agent::slowed::SLOW_STEP_ENV, SLOW_MS.to_string())
        .output()
        .expect("fleet can be started");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    fleet_tests::check!(
        output.status.success(),
        &out,
        output,
        "fleet run {name} failed"
    );
    let summary = read_summary(&out);
    assert_eq!(summary["completed"], true, "{stdout}");
    assert_no_leftovers(&prefix);
    (summary, out, stdout)
}

#[test]
fn a_fleet_meets_its_budget_under_a_slowed_step_and_counts_the_misses() {
    let scratch = Scratch::new("budget");
    let (summary, out, stdout) = slowed_run(&scratch, 10);
    let rows = csv(&out.join("agents.csv"));
    let computed: Vec<_> = rows.iter().filter(|r| r["triggered"] == "true").collect();
    assert_eq!(computed.len() as u64, AGENTS * TICKS);
    for row in &computed {
        // Each step came back by its budget, with the kind's fallback, named as a miss.
        assert_eq!(row["budget_missed"], "true", "{row:?}");
        assert_eq!(row["status"], "max_time", "{row:?}");
        assert!(
            matches!(
                row["fallback"].as_str(),
                "predesigned_saturated" | "shifted_candidate"
            ),
            "{row:?}"
        );
        let took: u64 = row["solve_time_us"].parse().expect("a number");
        assert!((10_000..(10 + MARGIN_MS) * 1000).contains(&took), "{row:?}");
    }
    assert_eq!(summary["budget_misses"], AGENTS * TICKS, "{summary}");
    let agents = summary["agents"].as_array().expect("agents");
    assert!(
        agents.iter().all(|a| a["budget_misses"] == TICKS),
        "{agents:?}"
    );
    assert_eq!(summary["step_budget_ms"]["fleet"], 10.0);
    assert!(
        stdout.contains(&format!(
            "steps that missed their compute budget: {}",
            AGENTS * TICKS
        )),
        "{stdout}"
    );

    // A budget above the slowed step: every step takes its time, none is a miss.
    let (summary, out, stdout) = slowed_run(&scratch, 1000);
    assert_eq!(summary["budget_misses"], 0, "{summary}");
    for row in csv(&out.join("agents.csv"))
        .iter()
        .filter(|r| r["triggered"] == "true")
    {
        assert_eq!(row["budget_missed"], "false", "{row:?}");
        let took: u64 = row["solve_time_us"].parse().expect("a number");
        assert!(took >= SLOW_MS * 1000, "{row:?}");
    }
    assert!(
        stdout.contains("steps that missed their compute budget: 0"),
        "{stdout}"
    );
}

/// Chapter 4's Example 1 for `TICKS` ticks from its files, `edit` applied to the merged text (base first,
/// then the variant's controller), loaded with the build's kinds.
fn example_1(edit: impl Fn(String) -> String) -> scenario::Scenario {
    let dir = fleet_tests::workspace().join("scenarios");
    let base = std::fs::read_to_string(dir.join("ch4-ex1-base.toml")).expect("base");
    let proposed = std::fs::read_to_string(dir.join("ch4-ex1-proposed.toml")).expect("variant");
    let controller = &proposed[proposed.find("[controller]").expect("a controller")..];
    let text = base.replace("duration_ticks = 100", &format!("duration_ticks = {TICKS}"))
        + "\n"
        + controller;
    scenario::load_str(
        &edit(text),
        &dir.join("budget.toml"),
        None,
        &kinds::REGISTRY,
    )
    .expect("valid scenario")
}

fn slowed(scenario: &scenario::Scenario, slow: Duration) -> InProcessFleet {
    InProcessFleet::with_controllers(scenario, &kinds::REGISTRY, |setup| {
        let inner = agent::build_controller(setup, &kinds::REGISTRY)?;
        Ok(Box::new(agent::slowed::Slowed::new(inner, slow)) as Box<dyn kind::Controller>)
    })
    .expect("fleet builds")
}

#[test]
fn the_in_process_runner_honours_fleet_and_vessel_budgets() {
    // Every vehicle 10 ms but vessel 2, whose own budget covers the slowed step.
    let text = formation(|text| {
        with_budget(text, 10).replacen("id = 2\n", "id = 2\nstep_budget_ms = 1000\n", 1)
    });
    let origin = fleet_tests::workspace().join("budget.toml");
    let scenario =
        scenario::load_str(&text, &origin, None, &kinds::REGISTRY).expect("valid scenario");
    let mut fleet = slowed(&scenario, Duration::from_millis(SLOW_MS));
    fleet.run().expect("runs");
    let stats = fleet.stats();
    assert_eq!(stats.steps, AGENTS * TICKS);
    let missing = (AGENTS - 1) * TICKS;
    assert_eq!(stats.budget_misses, missing, "{stats:?}");
    assert_eq!(
        stats.statuses.get(&kind::controller::SolveStatus::MaxTime),
        Some(&missing)
    );
    assert_eq!(stats.fallbacks.values().sum::<u64>(), missing, "{stats:?}");
    // Three vehicles stop at 10 ms, one takes its 30: far below four slowed steps.
    let per_tick_ms = stats.step_time_ns as f64 / 1e6 / TICKS as f64;
    let fastest = (3 * 10 + SLOW_MS) as f64;
    let bound = (3 * (10 + MARGIN_MS) + SLOW_MS + MARGIN_MS) as f64;
    assert!(
        per_tick_ms >= fastest && per_tick_ms < bound,
        "{per_tick_ms} ms a tick"
    );
}

#[test]
fn a_budget_that_is_kept_changes_nothing() {
    let free = example_1(|text| text);
    let budgeted = example_1(|text| {
        text.replacen(
            "kind = \"robust_consensus\"\n",
            "kind = \"robust_consensus\"\nstep_budget_ms = 60000\n",
            1,
        )
    });
    let mut a = InProcessFleet::from_scenario(&free, &kinds::REGISTRY).expect("builds");
    let mut b = InProcessFleet::from_scenario(&budgeted, &kinds::REGISTRY).expect("builds");
    assert_eq!(a.run().expect("runs"), b.run().expect("runs"));
    assert_eq!(b.stats().budget_misses, 0);
    assert_eq!(a.stats().fallbacks, b.stats().fallbacks);
}

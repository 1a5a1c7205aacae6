//! Chapter 6 end to end: tube-based DMPC platooning, each run a fleet of real processes
//! (coordinator, plant, one agent per vessel) over iceoryx2. Cost: six fleet runs, five of
//! seven agents and 60 ticks (about a second each) and one of twenty agents and 300 ticks
//! (about five seconds on two cores).

use std::path::{Path, PathBuf};

use fleet_tests::{leftover_shared_memory, remove_domain_counter, unique_prefix, Scratch};
use serde_json::Value;

/// The actuator bound of Section 6.5.
const ACTUATOR_BOUND_N: f64 = 40.0;
/// The terminal set level epsilon_i of Section 6.5.
const TERMINAL_LEVEL: f64 = 0.2;

fn run(name: &str, prefix: &str, scratch: &Scratch, out_name: &str) -> (Value, PathBuf) {
    fleet_tests::run_completed_into(name, prefix, scratch.path.join(out_name))
}

fn metric(summary: &Value, name: &str) -> f64 {
    summary["controller"]["metrics"][name]
        .as_f64()
        .unwrap_or_else(|| panic!("metric {name} is a number: {summary}"))
}

/// Every row of `tube.csv`: the largest input the plant applied over the tick (all RK4 stages).
fn applied_input_maxima(out: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(out.join("tube.csv")).expect("tube.csv written");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let column = header
        .iter()
        .position(|h| *h == "max_abs_u")
        .expect("max_abs_u column");
    lines
        .map(|line| {
            line.split(',')
                .nth(column)
                .expect("column")
                .parse()
                .expect("number")
        })
        .collect()
}

fn assert_no_leftovers(prefix: &str) {
    let leftovers = leftover_shared_memory(prefix);
    assert!(
        leftovers.is_empty(),
        "shared memory left behind: {leftovers:?}"
    );
    remove_domain_counter(prefix);
}

/// What the issue requires of the robust controller, for one run.
fn assert_robust_guarantees(name: &str, summary: &Value, out: &Path, vessels: usize, ticks: usize) {
    let maxima = applied_input_maxima(out);
    assert_eq!(
        maxima.len(),
        vessels * ticks,
        "{name}: one tube row per vessel and tick"
    );
    let worst = maxima.iter().copied().fold(0.0, f64::max);
    assert!(
        worst <= ACTUATOR_BOUND_N,
        "{name}: an applied input reached {worst} N"
    );
    assert_eq!(metric(summary, "max_abs_input_n"), worst, "{name}");
    let margin = metric(summary, "min_spacing_margin_m");
    assert!(margin >= 0.0, "{name}: spacing margin {margin} m");
    // Tube errors bounded: below the e^x_max that d_hat_safe assumed, for every vessel.
    let tube_x = metric(summary, "max_tube_error_x");
    let assumed = metric(summary, "tube_position_bound_m");
    assert!(
        tube_x <= assumed,
        "{name}: tube error {tube_x} m > assumed {assumed} m"
    );
    assert_eq!(
        summary["controller"]["metrics"]["tube_bound_exceeded_by"],
        serde_json::json!([]),
        "{name}"
    );
    assert!(metric(summary, "max_tube_error_v").is_finite());
    let nominal = metric(summary, "final_nominal_error");
    assert!(
        nominal < TERMINAL_LEVEL,
        "{name}: final nominal error {nominal}"
    );
    assert_eq!(metric(summary, "ticks_without_plan"), 0.0, "{name}");
    eprintln!(
        "{name}: max |u| {worst:.3} N, ancillary {:.3} N, margin {margin:.3} m, tube x {tube_x:.4} m \
         v {:.4} m/s, final ||z_bar|| {nominal:.2e}, fallbacks {}",
        metric(summary, "max_ancillary_input_n"),
        metric(summary, "max_tube_error_v"),
        summary["events"]["fallbacks"]
    );
}

#[test]
fn thesis_platoon_keeps_the_bound_the_spacing_and_the_tube() {
    let prefix = unique_prefix("ch6");
    let scratch = Scratch::new("ch6");
    let (summary, out) = run("ch6-platoon", &prefix, &scratch, "robust");
    assert_robust_guarantees("ch6-platoon", &summary, &out, 7, 60);
    for figure in [
        "fig6_2_positions.png",
        "fig6_3_errors.png",
        "fig6_4_inputs.png",
    ] {
        assert!(
            out.join("figures").join(figure).is_file(),
            "{figure} missing"
        );
    }
    assert_no_leftovers(&prefix);
}

#[test]
fn twenty_vessels_keep_the_same_guarantees() {
    let prefix = unique_prefix("ch6-20");
    let scratch = Scratch::new("ch6-20");
    let (summary, out) = run("ch6-platoon-20", &prefix, &scratch, "twenty");
    assert_robust_guarantees("ch6-platoon-20", &summary, &out, 20, 300);
    assert_no_leftovers(&prefix);
}

#[test]
fn without_the_ancillary_law_the_vessels_leave_the_tube() {
    let prefix = unique_prefix("ch6-base");
    let scratch = Scratch::new("ch6-base");
    let (robust, _) = run("ch6-platoon", &prefix, &scratch, "robust");
    let (nominal, _) = run("ch6-platoon-nominal", &prefix, &scratch, "nominal");
    let side_by_side = [
        "max_tube_error_x",
        "max_tube_error_v",
        "min_spacing_margin_m",
        "max_abs_input_n",
        "max_ancillary_input_n",
    ]
    .map(|m| {
        format!(
            "{m}: robust {:.4} / baseline {:.4}",
            metric(&robust, m),
            metric(&nominal, m)
        )
    });
    eprintln!("{}", side_by_side.join("\n"));
    let larger_tube = metric(&nominal, "max_tube_error_x") > metric(&robust, "max_tube_error_x");
    let smaller_margin =
        metric(&nominal, "min_spacing_margin_m") < metric(&robust, "min_spacing_margin_m");
    assert!(larger_tube || smaller_margin, "{}", side_by_side.join("\n"));
    assert_eq!(
        metric(&nominal, "max_ancillary_input_n"),
        0.0,
        "the baseline has no feedback"
    );
    assert_no_leftovers(&prefix);
}

#[test]
fn same_seed_gives_the_same_platoon_files() {
    let prefix = unique_prefix("ch6-det");
    let scratch = Scratch::new("ch6-det");
    let (first, a) = run("ch6-platoon", &prefix, &scratch, "a");
    let (second, b) = run("ch6-platoon", &prefix, &scratch, "b");
    for file in ["trajectories.csv", "tube.csv"] {
        let read = |dir: &Path| std::fs::read(dir.join(file)).expect("written");
        assert!(read(&a) == read(&b), "{file} differs between two runs");
    }
    assert_eq!(
        first["controller"]["metrics"],
        second["controller"]["metrics"]
    );
    assert_no_leftovers(&prefix);
}

/// Four times the thesis's disturbances: the tube's assumption (e^x_max) breaks, and the
/// run must say so (which vessels left their tube) rather than hide it or crash.
#[test]
fn disturbances_beyond_the_tube_are_reported_not_hidden() {
    let prefix = unique_prefix("ch6-strong");
    let scratch = Scratch::new("ch6-strong");
    let (summary, _) = run("ch6-platoon-strong", &prefix, &scratch, "strong");
    let exceeded = summary["controller"]["metrics"]["tube_bound_exceeded_by"]
        .as_array()
        .expect("a list of vessels")
        .len();
    let tube_x = metric(&summary, "max_tube_error_x");
    assert!(
        exceeded > 0,
        "tube errors {tube_x} m but no vessel reported: {summary}"
    );
    assert!(tube_x > metric(&summary, "tube_position_bound_m"));
    eprintln!(
        "ch6-platoon-strong: {exceeded} vessels left the tube, largest {tube_x:.3} m; max |u| {:.2} N; \
         margin {:.3} m; fallbacks {}",
        metric(&summary, "max_abs_input_n"),
        metric(&summary, "min_spacing_margin_m"),
        summary["events"]["fallbacks"]
    );
    assert_no_leftovers(&prefix);
}

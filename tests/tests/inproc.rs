//! The in-process runner (crate `inproc`) runs the same controllers, delays and plant as a fleet
//! of processes: the same scenario gives the same trajectories, digit for digit (Chapter 4's
//! Examples 1 and 2, and the Chapter 6 platoon, whose answers carry the ancillary plan). Cost:
//! three small fleet runs (under two seconds in all once the binaries are built) and the same
//! runs in-process.

use std::fmt::Write as _;

use fleet_tests::{check, remove_domain_counter, run_scenario, scenario, unique_prefix, Scratch};
use inproc::InProcessFleet;

/// `trajectories.csv`'s rows (without the header) from in-process tick records, numbers in the
/// file's shortest round-trip form.
fn rows(records: &[msgs::plant_to_coordinator::TickRecord]) -> Vec<String> {
    let mut rows = Vec::new();
    for record in records {
        let mut vessels: Vec<_> = record.rows.iter().collect();
        vessels.sort_by_key(|row| row.vessel);
        for row in vessels {
            let mut number = ryu::Buffer::new();
            let time = number.format(record.time_s).to_string();
            let mut line = format!("{},{time},{}", record.tick, row.vessel);
            for &value in row.state.iter().chain(&row.input).chain(&row.disturbance) {
                let _ = write!(line, ",{}", number.format(value));
            }
            rows.push(line);
        }
    }
    rows
}

#[test]
fn in_process_run_gives_the_fleet_runs_trajectories() {
    for name in ["ch4-ex1-proposed", "ch4-ex2-proposed", "ch6-platoon"] {
        let prefix = unique_prefix("inproc");
        let scratch = Scratch::new("inproc");
        let out = scratch.path.join(name);
        let output = run_scenario(&prefix, &scenario(name), &out);
        check!(
            output.status.success(),
            &out,
            output,
            "fleet run {name} failed"
        );
        let csv = std::fs::read_to_string(out.join("trajectories.csv")).expect("csv");
        let fleet_rows: Vec<&str> = csv.lines().skip(1).collect();

        let loaded = scenario::load(&scenario(name), &kinds::REGISTRY).expect("scenario loads");
        let mut fleet =
            InProcessFleet::from_scenario(&loaded, &kinds::REGISTRY).expect("fleet builds");
        let records = fleet.run().expect("in-process run");
        let local_rows = rows(&records);
        assert_eq!(fleet_rows.len(), local_rows.len(), "{name}: row count");
        for (tick, (a, b)) in fleet_rows.iter().zip(&local_rows).enumerate() {
            assert_eq!(a, b, "{name}: first difference at row {tick}");
        }
        assert!(fleet.stats().steps > 0);
        remove_domain_counter(&prefix);
    }
}

#[test]
fn in_process_refuses_scripted_faults() {
    let scenario = scenario::load(
        &fleet_tests::scenario("ch4-ex1-kill-restart"),
        &kinds::REGISTRY,
    )
    .expect("valid scenario");
    let error = inproc::InProcessFleet::from_scenario(&scenario, &kinds::REGISTRY)
        .expect_err("faults refused");
    assert!(error.to_string().contains("2 faults"), "{error}");
}

/// Cooling the caches between agents' turns (`fleet bench scale --cool-caches-kib`) changes the
/// timing only: the records are the uncooled run's, and the steps are timed.
#[test]
fn cooled_caches_leave_the_records_unchanged() {
    let loaded =
        scenario::load(&scenario("ch4-ex1-proposed"), &kinds::REGISTRY).expect("scenario loads");
    let mut warm = InProcessFleet::from_scenario(&loaded, &kinds::REGISTRY).expect("fleet builds");
    let warm_records = warm.run().expect("in-process run");
    let mut cooled =
        InProcessFleet::from_scenario(&loaded, &kinds::REGISTRY).expect("fleet builds");
    cooled.cool_caches_between_agents(256 * 1024, 64);
    let cooled_records = cooled.run().expect("cooled in-process run");
    assert_eq!(rows(&warm_records), rows(&cooled_records));
    assert_eq!(warm.stats().steps, cooled.stats().steps);
    assert!(cooled.stats().step_time_ns > 0 && cooled.stats().mean_step_us() > 0.0);
}

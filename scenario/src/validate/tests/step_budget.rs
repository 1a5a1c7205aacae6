//! `[controller] step_budget_ms` and `[[vessel]] step_budget_ms`.

use super::{edited, fails, load, VALID};

const CONTROLLER: &str = "kind = \"probe\"\n";

#[test]
fn no_budget_by_default() {
    let s = load(VALID).expect("valid");
    assert!(!s.step_budget.is_set());
    assert_eq!(s.step_budget.micros_of(1), None);
}

#[test]
fn the_fleet_budget_and_a_vessel_override() {
    let text = edited(CONTROLLER, "kind = \"probe\"\nstep_budget_ms = 2.5\n").replacen(
        "id = 3\n",
        "id = 3\nstep_budget_ms = 40\n",
        1,
    );
    let s = load(&text).expect("valid");
    // The kind's section never sees the key (the probe denies unknown fields).
    assert_eq!(s.step_budget.fleet_ms, Some(2.5));
    assert_eq!(s.step_budget.micros_of(1), Some(2500));
    assert_eq!(s.step_budget.micros_of(3), Some(40_000));
    let line = s.summary_line();
    assert!(
        line.ends_with(", step budget 2.5 ms (vessels with their own: 1)"),
        "{line}"
    );
    assert_eq!(load(&s.resolved_toml).expect("round trip"), s);
}

#[test]
fn a_vessel_budget_alone() {
    let text = VALID.replacen("id = 2\n", "id = 2\nstep_budget_ms = 0.01\n", 1);
    let s = load(&text).expect("valid");
    assert_eq!(s.step_budget.fleet_ms, None);
    assert_eq!(
        (s.step_budget.micros_of(1), s.step_budget.micros_of(2)),
        (None, Some(10))
    );
}

#[test]
fn bad_budgets_name_the_field_and_the_range() {
    let field = "controller.step_budget_ms";
    for bad in ["0", "0.0", "-5", "0.001", "600001", "1e9"] {
        let to = format!("kind = \"probe\"\nstep_budget_ms = {bad}\n");
        fails(CONTROLLER, &to, field, "must be in [0.01, 6e5] ms");
    }
    let to = "kind = \"probe\"\nstep_budget_ms = \"5\"\n";
    fails(
        CONTROLLER,
        to,
        field,
        "expected a number of milliseconds, found string",
    );
    let to = "kind = \"probe\"\nstep_budget_ms = nan\n";
    fails(CONTROLLER, to, field, "every number must be finite");
    // The vessel's, by its place in the file.
    let text = VALID.replacen("id = 3\n", "id = 3\nstep_budget_ms = -1.0\n", 1);
    let err = load(&text).expect_err("refused");
    assert_eq!(err.field, "vessel[1].step_budget_ms", "{err}");
    assert!(
        err.reason.contains("is -1, must be in [0.01, 6e5] ms"),
        "{err}"
    );
    let text = VALID.replacen("id = 3\n", "id = 3\nstep_budget_ms = true\n", 1);
    assert_eq!(
        load(&text).expect_err("refused").field,
        "vessel[1].step_budget_ms"
    );
}

#[test]
fn the_kind_still_refuses_its_own_unknown_fields() {
    fails(
        CONTROLLER,
        "kind = \"probe\"\nstep_budget = 5\n",
        "controller.step_budget",
        "unknown field",
    );
}

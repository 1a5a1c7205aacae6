//! Rules on the document as a whole: decoding, timing, model, input bound.

use super::{edited, fails, load};

// ---- deserialisation errors ---------------------------------------------

#[test]
fn unknown_top_level_field() {
    fails(
        "seed = 7\n",
        "seed = 7\nsede = 8\n",
        "sede",
        "unknown field",
    );
}

#[test]
fn unknown_field_in_nested_table() {
    fails(
        "inf_norm = 0.3",
        "inf_norm = 0.3\ntwo_norm = 1.0",
        "input_bound.two_norm",
        "unknown field",
    );
}

#[test]
fn unknown_field_in_vessel_and_tagged_tables() {
    fails(
        "id = 3\n",
        "id = 3\ncolour = 1\n",
        "vessel[1].colour",
        "unknown field",
    );
    fails(
        "gain = 0.3",
        "gain = 0.3\nalpha = 1.0",
        "controller.alpha",
        "unknown field",
    );
    fails(
        "{ kind = \"none\" }",
        "{ kind = \"none\", x = 1 }",
        "vessel[0].disturbance.x",
        "unknown field",
    );
    fails(
        "ticks = 2 }",
        "ticks = 2, jitter = 1 }",
        "communication.link[0].delay.jitter",
        "unknown field",
    );
}

#[test]
fn wrong_type_names_the_field() {
    fails(
        "duration_ticks = 80",
        "duration_ticks = \"80\"",
        "duration_ticks",
        "invalid type",
    );
    fails(
        "initial_state = [0.0, 1.0]",
        "initial_state = [0.0, true]",
        "vessel[1].initial_state[1]",
        "invalid type",
    );
}

#[test]
fn missing_field_names_the_field() {
    fails("seed = 7\n", "", "seed", "missing field");
    fails("id = 3\n", "", "vessel[1].id", "missing field");
    fails("gain = 0.3\n", "", "controller.gain", "missing field");
    fails("kind = \"probe\"\n", "", "controller.kind", "missing field");
}

#[test]
fn unknown_kind_is_rejected() {
    fails(
        "\"probe\"",
        "\"probes\"",
        "controller.kind",
        "unknown kind `probes`",
    );
}

#[test]
fn integer_out_of_type_range() {
    fails("id = 3\n", "id = 70000\n", "vessel[1].id", "u16");
    fails("seed = 7", "seed = -7", "seed", "u64");
}

#[test]
fn non_finite_floats_are_rejected() {
    fails("gain = 0.3", "gain = nan", "controller.gain", "finite");
    fails("[-1.15, 0.0]", "[-inf, 0.0]", "model.a[1][0]", "finite");
}

// ---- timing --------------------------------------------------------------

#[test]
fn sampling_period_must_be_positive() {
    fails(
        "sampling_period_s = 1.0",
        "sampling_period_s = 0.0",
        "sampling_period_s",
        "> 0",
    );
    fails(
        "sampling_period_s = 1.0",
        "sampling_period_s = -1",
        "sampling_period_s",
        "> 0",
    );
}

#[test]
fn duration_ticks_range() {
    fails(
        "duration_ticks = 80",
        "duration_ticks = 0",
        "duration_ticks",
        "1..=10000000",
    );
    fails(
        "duration_ticks = 80",
        "duration_ticks = 10000001",
        "duration_ticks",
        "1..=10000000",
    );
    assert!(load(&edited("duration_ticks = 80", "duration_ticks = 10000000")).is_ok());
}

#[test]
fn tick_deadline_range() {
    fails(
        "tick_deadline_ms = 5000",
        "tick_deadline_ms = 0",
        "clock.tick_deadline_ms",
        "1..=600000",
    );
    fails(
        "tick_deadline_ms = 5000",
        "tick_deadline_ms = 600001",
        "clock.tick_deadline_ms",
        "1..=600000",
    );
}

#[test]
fn clock_mode_must_be_lockstep_or_realtime() {
    fails(
        "mode = \"lockstep\"",
        "mode = \"wallclock\"",
        "clock.mode",
        "unknown variant",
    );
}

// ---- model ---------------------------------------------------------------

#[test]
fn model_a_must_be_non_empty_rectangular_and_square() {
    fails(
        "a = [[0.0, 1.0], [-1.15, 0.0]]",
        "a = []",
        "model.a",
        "at least one row",
    );
    fails(
        "a = [[0.0, 1.0], [-1.15, 0.0]]",
        "a = [[0.0, 1.0], [-1.15]]",
        "model.a",
        "row 1 has 1 entries, expected 2",
    );
    fails(
        "a = [[0.0, 1.0], [-1.15, 0.0]]",
        "a = [[0.0, 1.0]]",
        "model.a",
        "must be square, but is 1x2",
    );
}

#[test]
fn model_b_rows_and_columns() {
    fails(
        "b = [[0.5], [0.5]]",
        "b = [[0.5]]",
        "model.b",
        "has 1 rows, expected n = 2",
    );
    fails(
        "b = [[0.5], [0.5]]",
        "b = [[0.5, 1.0], [0.5]]",
        "model.b",
        "row 1 has 1 entries, expected 2",
    );
    fails("b = [[0.5], [0.5]]", "b = [[], []]", "model.b", "empty");
}

#[test]
fn substeps_range_for_continuous_model() {
    let text = edited(
        "kind = \"linear_discrete\"",
        "kind = \"linear_continuous\"\nsubsteps = 0",
    );
    let err = load(&text).expect_err("invalid");
    assert_eq!(err.field, "model.substeps");
    let text = edited(
        "kind = \"linear_discrete\"",
        "kind = \"linear_continuous\"\nsubsteps = 10001",
    );
    assert_eq!(load(&text).expect_err("invalid").field, "model.substeps");
}

#[test]
fn input_bound_must_be_positive() {
    fails(
        "inf_norm = 0.3",
        "inf_norm = 0.0",
        "input_bound.inf_norm",
        "> 0",
    );
}

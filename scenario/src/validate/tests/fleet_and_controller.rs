//! Rules on the fleet, links, controller and communication graph.

use super::{edited, fails, load, VALID};

// ---- fleet ---------------------------------------------------------------

#[test]
fn fleet_must_not_be_empty() {
    let head = VALID.split("[[vessel]]").next().unwrap_or_default();
    let controller = VALID.split("[controller]").nth(1).unwrap_or_default();
    let text = format!("{head}[controller]{controller}").replace(
        "[[communication.link]]\nfrom = 1\nto = 2\ndelay = { kind = \"fixed\", ticks = 2 }\n",
        "",
    );
    let err = load(&text).expect_err("empty fleet");
    assert_eq!(err.field, "vessel");
    assert!(err.reason.contains("empty"), "{err}");
}

/// VALID with its links and vessels replaced by `vessels`.
fn with_vessels(vessels: &str) -> String {
    let head = VALID
        .split("[[communication.link]]")
        .next()
        .unwrap_or_default();
    let controller = VALID.split("[controller]").nth(1).unwrap_or_default();
    format!("{head}{vessels}[controller]{controller}")
}

#[test]
fn fleet_size_is_bounded() {
    let vessels: String = (1..=4097)
        .map(|id| format!("[[vessel]]\nid = {id}\ninitial_state = [0.0, 0.0]\n"))
        .collect();
    let err = load(&with_vessels(&vessels)).expect_err("too many");
    assert_eq!(err.field, "vessel");
    assert!(err.reason.contains("at most 4096"), "{err}");
}

#[test]
fn a_fleet_beyond_the_id_range_is_refused_by_its_size() {
    let vessels: String = (1..=100_000)
        .map(|id| {
            format!(
                "[[vessel]]\nid = {id}\ninitial_state = [0.0, 0.0]\nneighbours = [{}]\n",
                id + 1
            )
        })
        .collect();
    let err = load(&with_vessels(&vessels)).expect_err("too many");
    assert_eq!(err.field, "vessel", "{err}");
    assert!(err.reason.contains("100000 vessels, at most 4096"), "{err}");
}

#[test]
fn vessel_ids_are_nonzero_and_unique() {
    fails("id = 3\n", "id = 0\n", "vessel[1].id", "1..=65535");
    fails(
        "id = 3\n",
        "id = 1\n",
        "vessel[1].id",
        "duplicate vessel id 1 (also used by vessel[0])",
    );
}

#[test]
fn initial_state_length() {
    fails(
        "initial_state = [0.0, 1.0]",
        "initial_state = [0.0]",
        "vessel[1].initial_state",
        "expected n = 2",
    );
}

#[test]
fn disturbance_vectors_length_and_sign() {
    fails(
        "bound = [0.01, 0.01]",
        "bound = [0.01]",
        "vessel[1].disturbance.bound",
        "expected n = 2",
    );
    fails(
        "bound = [0.01, 0.01]",
        "bound = [0.01, -0.01]",
        "vessel[1].disturbance.bound",
        ">= 0",
    );
    fails(
        "amplitude = [0.1, 0.0]",
        "amplitude = [-0.1, 0.0]",
        "vessel[2].disturbance.amplitude",
        ">= 0",
    );
    fails(
        "angular_frequency = [0.5, 0.5]",
        "angular_frequency = [0.5]",
        "vessel[2].disturbance.angular_frequency",
        "expected n = 2",
    );
    fails(
        "phase = [0.0, 1.0]",
        "phase = [0.0, 1.0, 2.0]",
        "vessel[2].disturbance.phase",
        "expected n = 2",
    );
}

#[test]
fn neighbours_must_exist() {
    fails(
        "neighbours = [1, 2]",
        "neighbours = [1, 9]",
        "vessel[1].neighbours",
        "vessel 9 does not exist",
    );
}

#[test]
fn neighbours_no_self_loop() {
    fails(
        "neighbours = [1, 2]",
        "neighbours = [1, 3]",
        "vessel[1].neighbours",
        "lists itself",
    );
}

#[test]
fn neighbours_no_duplicates() {
    fails(
        "neighbours = [1, 2]\nweights",
        "neighbours = [1, 1]\nweights",
        "vessel[1].neighbours",
        "listed twice",
    );
}

#[test]
fn weights_length_and_sign() {
    fails(
        "weights = [0.25, 0.75]",
        "weights = [1.0]",
        "vessel[1].weights",
        "expected 2 (one per neighbour)",
    );
    fails(
        "weights = [0.25, 0.75]",
        "weights = [0.25, 0.0]",
        "vessel[1].weights",
        "must be > 0",
    );
    fails(
        "weights = [0.25, 0.75]",
        "weights = [-0.25, 1.0]",
        "vessel[1].weights",
        "entry 0",
    );
}

// ---- links ---------------------------------------------------------------

#[test]
fn link_override_must_be_an_existing_edge() {
    fails(
        "from = 1\nto = 2",
        "from = 1\nto = 9",
        "communication.link[0].to",
        "vessel 9 does not exist",
    );
    let text = edited("neighbours = [2, 3]", "neighbours = [3]")
        .replace("neighbours = [3, 1]", "neighbours = [3]");
    let err = load(&text).expect_err("edge 1->2 removed");
    assert_eq!(err.field, "communication.link[0]");
    assert!(err.reason.contains("no link 1->2"), "{err}");
}

#[test]
fn link_override_only_once() {
    let dup = "[[communication.link]]\nfrom = 1\nto = 2\ndelay = { kind = \"fixed\", ticks = 2 }\n";
    let err = load(&edited(dup, &format!("{dup}{dup}"))).expect_err("duplicate override");
    assert_eq!(err.field, "communication.link[1]");
    assert!(err.reason.contains("already overridden"), "{err}");
}

#[test]
fn delay_ticks_range() {
    fails(
        "ticks = 2 }",
        "ticks = 0 }",
        "communication.link[0].delay.ticks",
        ">= 1",
    );
    fails(
        "ticks = 2 }",
        "ticks = 1001 }",
        "communication.link[0].delay.ticks",
        "at most 1000",
    );
    fails(
        "min_ticks = 1",
        "min_ticks = 0",
        "communication.delay.min_ticks",
        ">= 1",
    );
    fails(
        "max_ticks = 3",
        "max_ticks = 1001",
        "communication.delay.max_ticks",
        "at most 1000",
    );
}

#[test]
fn delay_min_not_above_max() {
    fails(
        "min_ticks = 1",
        "min_ticks = 4",
        "communication.delay.min_ticks",
        "greater than max_ticks = 3",
    );
}

// ---- controller ----------------------------------------------------------

#[test]
fn a_kind_s_field_errors_reach_the_user_with_the_field() {
    fails(
        "horizon = 10",
        "horizon = 0",
        "controller.horizon",
        "must be in 1..=100",
    );
    fails("gain = 0.3", "gain = -1.0", "controller.gain", "> 0");
}

#[test]
fn graph_must_be_undirected() {
    let one_way = "neighbours = [2]";
    fails(
        "neighbours = [1, 2]\nweights = [0.25, 0.75]",
        one_way,
        "vessel[0].neighbours",
        "vessel 3 does not list vessel 1",
    );
}

#[test]
fn graph_must_be_connected() {
    let text = edited("neighbours = [2, 3]", "neighbours = []")
        .replace(
            "neighbours = [1, 2]\nweights = [0.25, 0.75]",
            "neighbours = [2]",
        )
        .replace("neighbours = [3, 1]", "neighbours = [3]")
        .replace("from = 1\nto = 2\ndelay", "from = 3\nto = 2\ndelay");
    let err = load(&text).expect_err("vessel 1 isolated");
    assert_eq!(err.field, "vessel");
    assert!(
        err.reason
            .contains("vessels 2, 3 are unreachable from vessel 1"),
        "{err}"
    );
}

#[test]
fn graph_rules_apply_only_when_the_kind_asks() {
    let one_way = edited(
        "neighbours = [1, 2]\nweights = [0.25, 0.75]",
        "neighbours = [2]",
    );
    assert_eq!(
        load(&one_way).expect_err("directed").field,
        "vessel[0].neighbours"
    );
    let unasked = one_way.replace("undirected_graph = true\n", "");
    load(&unasked).expect("a kind without the requirement runs on a directed graph");
}

#[test]
fn single_vessel_fleet_is_valid() {
    let s = load(&with_vessels(
        "[[vessel]]\nid = 5\ninitial_state = [0.0, 0.0]\n",
    ))
    .expect("valid");
    assert!(s.links.is_empty());
    assert_eq!(
        s.summary_line(),
        "ring3: 1 vessel, n=2, m=1, 80 ticks of 1 s, probe N=10"
    );
}

// ---- processes -------------------------------------------------------------

fn grouped(k: &str) -> String {
    let section = format!("[processes]\nagents_per_process = {k}\n\n[controller]");
    edited("[controller]", &section)
}

#[test]
fn one_agent_a_process_by_default_and_groups_of_k_in_id_order() {
    let single = load(VALID).expect("valid");
    let names: Vec<String> = single
        .agent_processes()
        .into_iter()
        .map(|p| p.name)
        .collect();
    assert_eq!(names, ["agent-1", "agent-2", "agent-3"]);
    let pairs = load(&grouped("2")).expect("valid");
    let processes = pairs.agent_processes();
    let names: Vec<&str> = processes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["agents-1-2", "agent-3"]);
    assert_eq!(processes[0].agents, [1, 2]);
    // A process fault on agent 2 takes its process; a link fault only agent 2.
    assert_eq!(crate::agents_a_fault_takes(&processes, 2, false), [1, 2]);
    assert_eq!(crate::agents_a_fault_takes(&processes, 2, true), [2]);
    // More than the fleet: one process for all.
    let all = load(&grouped("100")).expect("valid");
    assert_eq!(all.agent_processes().len(), 1);
}

#[test]
fn agents_per_process_is_a_positive_count_in_range() {
    let group = |k: &str| format!("[processes]\nagents_per_process = {k}\n\n[controller]");
    for bad in ["0", "5000", "-1", "1.5", "\"two\""] {
        fails(
            "[controller]",
            &group(bad),
            "processes.agents_per_process",
            "",
        );
    }
    let unknown = "[processes]\ngroup = 2\n\n[controller]";
    fails(
        "[controller]",
        unknown,
        "processes.group",
        "agents_per_process",
    );
}

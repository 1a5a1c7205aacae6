//! The Chapter 3 parts of the wire: the oscillator's and the min-max controller's sections as
//! their own bytes behind their names (strict both ways), the oscillator's `d = [w, v]`
//! disturbance in the plant's setup, the agent's problem built from its setup, and the
//! self-triggering fields of a step report.

use kind::{ControllerKind, DynModelKind, Fleet, FleetVessel, ModelKind, ModelPlugin, Registry};
use minmax::{MinMaxKind, MinMaxSection, OscillatorKind, OscillatorParams, TriggerCost};
use msgs::agent_to_coordinator::{AgentReport, SolveStatus, StepReport};
use msgs::clock::{AgentClockSetup, ClockSetup};
use msgs::coordinator_to_all::{
    AgentSetup, DisturbanceSetup, KindSetup, ModelSetup, PlantSetup, PlantVessel, Setup,
};
use msgs::{decode, encode, KindName, RunId, VesselId};

const REGISTRY: &Registry = &kinds::REGISTRY;

fn thesis_oscillator() -> OscillatorParams {
    OscillatorParams {
        mass: 1.0,
        stiffness: 0.33,
        damping: 1.1,
    }
}

fn oscillator_setup(disturbance_dim: u32) -> ModelSetup {
    ModelSetup {
        model: KindSetup {
            kind: KindName::new(OscillatorKind::NAME).expect("valid name"),
            params: kind::encode_params(&thesis_oscillator()),
        },
        vessel: Vec::new(),
        state_dim: 2,
        input_dim: 1,
        disturbance_dim,
    }
}

fn plant(disturbance_len: usize) -> Setup {
    Setup::Plant(PlantSetup {
        run: RunId::new("ch3").expect("valid run id"),
        seed: 1,
        sampling_period_s: 0.3,
        duration_ticks: 50,
        tick_deadline_ms: 1000,
        startup_timeout_ms: 1000,
        input_bound_inf: 4.0,
        vessels: vec![PlantVessel {
            id: VesselId::new(3).expect("valid id"),
            model: oscillator_setup(2),
            initial_state: vec![-2.0, 0.5],
            disturbance: DisturbanceSetup::Sine {
                amplitude: vec![0.15; disturbance_len],
                angular_frequency: vec![0.1; disturbance_len],
                phase: vec![0.0; disturbance_len],
            },
        }],
        faults: vec![],
        clock: ClockSetup::LOCKSTEP,
    })
}

/// The section of `scenarios/ch3-base.toml`.
fn section() -> MinMaxSection {
    MinMaxSection {
        horizon: 5,
        max_interval: 4,
        state_weight_q: vec![vec![0.6, 0.0], vec![0.0, 0.6]],
        coupling_weight_q: vec![vec![0.5, 0.0], vec![0.0, 0.5]],
        input_weight_r: vec![vec![1.0]],
        terminal_weight_p: vec![vec![8.05, 2.9], vec![2.9, 3.48]],
        terminal_level_squared: 6.0,
        terminal_gain: vec![vec![-0.87, -1.04]],
        h_bar: 1.1,
        consistency_bound: 3.58,
        position_max: 1.95,
        w_bound: 0.1,
        v_bound: 0.15,
        coupled: false,
        max_scp_iterations: 10,
        trigger_cost: TriggerCost::WorstCase,
    }
}

fn agent(section: &MinMaxSection) -> AgentSetup {
    AgentSetup {
        run: RunId::new("ch3").expect("valid run id"),
        id: VesselId::new(3).expect("valid id"),
        fleet_index: 2,
        seed: 1,
        sampling_period_s: 0.3,
        duration_ticks: 50,
        tick_deadline_ms: 1000,
        startup_timeout_ms: 1000,
        fleet_size: 5,
        state_dim: 2,
        input_dim: 1,
        initial_state: vec![-2.0, 0.5],
        model: oscillator_setup(2),
        neighbours: vec![],
        input_bound_inf: 4.0,
        broadcast_extension: 3,
        controller: KindSetup {
            kind: KindName::new(MinMaxKind::NAME).expect("valid name"),
            params: kind::encode_params(section),
        },
        clock: AgentClockSetup {
            clock: ClockSetup::LOCKSTEP,
            offset_ms: 0.0,
            drift_ppm: 0.0,
            jitter_ms: 0.0,
        },
        step_budget_us: None,
    }
}

fn fleet() -> Fleet {
    Fleet {
        model: "oscillator".into(),
        model_params: kind::encode_params(&thesis_oscillator()),
        state_dim: 2,
        input_dim: 1,
        sampling_period_s: 0.3,
        duration_ticks: 50,
        input_bound_inf: 4.0,
        vessels: vec![FleetVessel {
            id: 1,
            file_index: 0,
            model_vessel: Vec::new(),
            initial_state: vec![0.0, 0.0],
            neighbours: vec![],
        }],
        links: vec![],
    }
}

#[test]
fn the_oscillator_section_gives_its_shape_and_refuses_a_bad_mass() {
    let kind = ModelPlugin::<OscillatorKind>::NEW;
    let body: toml::Value =
        toml::from_str("mass = 1.0\nstiffness = 0.33\ndamping = 1.1\n").expect("TOML parses");
    let bytes = kind.section(body).expect("valid section");
    let (_, shape) = kind.vessel(&bytes, None, "model", 0.3).expect("a model");
    assert_eq!((shape.state_dim(), shape.input_dim()), (2, 1));
    let names: Vec<String> = shape
        .disturbances()
        .iter()
        .map(|q| q.name.to_string())
        .collect();
    assert_eq!(names, ["w", "v"]);
    let decoded: OscillatorParams = kind::decode_params(&bytes).expect("strict decode");
    assert_eq!(decoded, thesis_oscillator());
    let zero: toml::Value =
        toml::from_str("mass = 0.0\nstiffness = 0.33\ndamping = 1.1\n").expect("TOML parses");
    let zero = kind.section(zero).expect("decodes");
    let error = kind
        .vessel(&zero, None, "model", 0.3)
        .expect_err("mass must be > 0");
    assert_eq!(error.field, "model.mass");
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(
        kind.build(&longer, &[], 0.3).is_err(),
        "trailing bytes refused"
    );
}

#[test]
fn the_plant_setup_carries_d_of_length_two() {
    let setup = plant(2);
    assert_eq!(decode::<Setup>(&encode(&setup)).expect("decodes"), setup);
    assert!(
        decode::<Setup>(&encode(&plant(3))).is_err(),
        "d has length 2"
    );
    assert!(REGISTRY.model(OscillatorKind::NAME).is_some());
}

#[test]
fn the_min_max_section_round_trips_and_is_checked_against_the_fleet() {
    let bytes = kind::encode_params(&section());
    let decoded: MinMaxSection = kind::decode_params(&bytes).expect("strict decode");
    assert_eq!(decoded, section());
    assert_eq!(MinMaxKind::validate(&section(), &fleet()), Ok(()));
    let mut long = section();
    long.max_interval = 6;
    let error = MinMaxKind::validate(&long, &fleet()).expect_err("H_bar <= N");
    assert_eq!(error.field, "controller.max_interval");
    let mut wrong = section();
    wrong.terminal_gain = vec![vec![-0.87], vec![-1.04]];
    let error = MinMaxKind::validate(&wrong, &fleet()).expect_err("K is 1 x 2");
    assert_eq!(error.field, "controller.terminal_gain");
    let mut one = section();
    one.horizon = 1;
    let error = MinMaxKind::validate(&one, &fleet()).expect_err("two stages at least");
    assert_eq!(error.field, "controller.horizon");
    let mut linear = fleet();
    linear.model = "linear_discrete".into();
    let error = MinMaxKind::validate(&section(), &linear).expect_err("needs the oscillator");
    assert_eq!(error.field, "controller.kind");
}

#[test]
fn the_agent_problem_takes_the_model_bound_and_delay_from_its_setup() {
    let params = minmax::problem(&section(), &agent(&section())).expect("builds");
    assert_eq!(params.model, minmax::Oscillator::thesis());
    assert_eq!((params.horizon, params.max_interval), (5, 4));
    assert_eq!(params.terminal_weight_p[(0, 1)], 2.9);
    assert_eq!(params.terminal_gain[(0, 1)], -1.04);
    assert_eq!(params.input_weight_r[(0, 0)], 1.0);
    assert_eq!(params.terminal_level, 6.0f64.sqrt());
    assert_eq!((params.u_max, params.max_delay_ticks), (4.0, 3));
    assert!(!params.coupled);
    // x*(0..=N) plus the longest zero tail H_bar + tau_bar: 6 + 4 + 3.
    assert_eq!(params.broadcast_len(), 13);
    let controller = agent::build_controller(&agent(&section()), REGISTRY).expect("builds");
    assert_eq!(controller.name(), "min_max_decentralised");
}

#[test]
fn step_report_carries_the_triggering_interval_and_consistency_flag() {
    let report = AgentReport::Step(StepReport {
        agent: VesselId::new(2).expect("valid id"),
        tick: 12,
        triggered: true,
        solve_time_us: 4000,
        status: SolveStatus::Solved,
        cost: 3.5,
        fallback: None,
        hold_ticks: 4,
        consistency_active: true,
        budget_missed: false,
    });
    assert_eq!(
        decode::<AgentReport>(&encode(&report)).expect("decodes"),
        report
    );
}

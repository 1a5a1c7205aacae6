//! The Chapter 3 parts of the wire: the oscillator model with its `d = [w, v]` disturbance, the
//! min-max controller setup, and the self-triggering fields of a step report.

use msgs::agent_to_coordinator::{AgentReport, SolveStatus, StepReport};
use msgs::clock::{AgentClockSetup, ClockSetup};
use msgs::coordinator_to_all::{
    AgentSetup, ControllerSetup, DisturbanceSetup, MinMaxSetup, ModelSetup, PlantSetup,
    PlantVessel, Setup, TriggerCost,
};
use msgs::{decode, encode, Matrix, RunId, VesselId};

fn matrix(rows: u32, cols: u32, data: &[f64]) -> Matrix {
    Matrix {
        rows,
        cols,
        data: data.to_vec(),
    }
}

fn oscillator() -> ModelSetup {
    ModelSetup::Oscillator {
        mass: 1.0,
        stiffness: 0.33,
        damping: 1.1,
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
            model: oscillator(),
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

fn min_max() -> MinMaxSetup {
    MinMaxSetup {
        mass: 1.0,
        stiffness: 0.33,
        damping: 1.1,
        horizon: 5,
        max_interval: 4,
        state_weight_q: matrix(2, 2, &[0.6, 0.0, 0.0, 0.6]),
        coupling_weight_q: matrix(2, 2, &[0.5, 0.0, 0.0, 0.5]),
        input_weight_r: matrix(1, 1, &[1.0]),
        terminal_weight_p: matrix(2, 2, &[8.05, 2.9, 2.9, 3.48]),
        terminal_level: 6.0f64.sqrt(),
        terminal_gain: matrix(1, 2, &[-0.87, -1.04]),
        h_bar: 1.1,
        consistency_bound: 3.58,
        u_max: 4.0,
        position_max: 1.95,
        w_bound: 0.1,
        v_bound: 0.15,
        max_delay_ticks: 3,
        coupled: true,
        max_scp_iterations: 10,
        trigger_cost: TriggerCost::WorstCase,
    }
}

fn agent(controller: MinMaxSetup) -> Setup {
    Setup::Agent(Box::new(AgentSetup {
        run: RunId::new("ch3").expect("valid run id"),
        id: VesselId::new(3).expect("valid id"),
        seed: 1,
        sampling_period_s: 0.3,
        duration_ticks: 50,
        tick_deadline_ms: 1000,
        startup_timeout_ms: 1000,
        fleet_size: 5,
        state_dim: 2,
        input_dim: 1,
        initial_state: vec![-2.0, 0.5],
        model: ModelSetup::Oscillator {
            mass: 1.0,
            stiffness: 0.33,
            damping: 1.1,
        },
        neighbours: vec![],
        input_bound_inf: 4.0,
        broadcast_extension: 3,
        controller: ControllerSetup::MinMax(Box::new(controller)),
        clock: AgentClockSetup {
            clock: ClockSetup::LOCKSTEP,
            offset_ms: 0.0,
            drift_ppm: 0.0,
            jitter_ms: 0.0,
        },
    }))
}

#[test]
fn oscillator_dimensions_and_disturbance_of_two() {
    assert_eq!(oscillator().dims(), (2, 1));
    assert_eq!(oscillator().disturbance_dim(), 2);
    let setup = plant(2);
    assert_eq!(decode::<Setup>(&encode(&setup)).expect("decodes"), setup);
    assert!(
        decode::<Setup>(&encode(&plant(3))).is_err(),
        "d has length 2"
    );
}

#[test]
fn oscillator_with_a_non_positive_mass_is_refused() {
    let Setup::Plant(mut setup) = plant(2) else {
        unreachable!("plant() builds a plant setup")
    };
    setup.vessels[0].model = ModelSetup::Oscillator {
        mass: 0.0,
        stiffness: 0.33,
        damping: 1.1,
    };
    assert!(decode::<Setup>(&encode(&Setup::Plant(setup))).is_err());
}

#[test]
fn min_max_setup_round_trips_and_is_checked() {
    let setup = agent(min_max());
    assert_eq!(decode::<Setup>(&encode(&setup)).expect("decodes"), setup);
    let mut nan = min_max();
    nan.h_bar = f64::NAN;
    assert!(decode::<Setup>(&encode(&agent(nan))).is_err());
    let mut long = min_max();
    long.max_interval = 6;
    assert!(
        decode::<Setup>(&encode(&agent(long))).is_err(),
        "H_bar <= N"
    );
    let mut wrong = min_max();
    wrong.terminal_gain = matrix(2, 1, &[-0.87, -1.04]);
    assert!(
        decode::<Setup>(&encode(&agent(wrong))).is_err(),
        "K is 1 x 2"
    );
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
    });
    assert_eq!(
        decode::<AgentReport>(&encode(&report)).expect("decodes"),
        report
    );
}

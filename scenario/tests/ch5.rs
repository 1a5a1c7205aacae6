//! The Chapter 5 scenarios load with the values the thesis prints (and note 6's d_3r).

use std::path::Path;

use scenario::{ControllerSpec, DisturbanceSpec, DlmpcModeSpec, ModelSpec};

fn load(name: &str) -> scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}.toml"));
    scenario::load(&path, &kinds::REGISTRY).expect("ships valid")
}

#[test]
fn table_5_1_scenarios_carry_the_printed_parameters() {
    let s = load("ch5-test2-aux-noeso");
    assert_eq!((s.state_dim, s.input_dim, s.duration_ticks), (6, 3, 150));
    assert_eq!(s.input_bound_inf, 1000.0);
    let ModelSpec::Auv3Dof { params, substeps } = &s.model else {
        panic!("auv model expected")
    };
    assert_eq!(
        (params.mass, params.inertia_z, *substeps),
        (116.0, 13.1, 10)
    );
    let ControllerSpec::Dlmpc(spec) = &s.controller else {
        panic!("dlmpc expected")
    };
    assert_eq!(spec.mode, DlmpcModeSpec::Auxiliary);
    assert!(!spec.use_observer);
    assert_eq!(spec.horizon, 6);
    assert_eq!(spec.formation[2], (3, [-1.0, 0.0]));
    assert_eq!(spec.observer_gains, [5.0, 6.0, 8.0]);
    assert!(s
        .vessels
        .iter()
        .all(|v| v.disturbance == DisturbanceSpec::OceanCurrent531));
    let t1 = load("ch5-test1-no-ca");
    assert!(t1
        .vessels
        .iter()
        .all(|v| v.disturbance == DisturbanceSpec::None));
    let ControllerSpec::Dlmpc(spec) = &t1.controller else {
        panic!("dlmpc expected")
    };
    assert!(!spec.collision_avoidance && spec.mode == DlmpcModeSpec::Mpc);
}

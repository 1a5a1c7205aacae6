//! The Chapter 5 scenarios load with the values the thesis prints (and note 6's d_3r).

use std::path::Path;

use dlmpc::{AuvSection, DlmpcMode, DlmpcSection};
use scenario::DisturbanceSpec;

fn load(name: &str) -> scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    scenario::load(&path, &kinds::REGISTRY).expect("ships valid")
}

/// The `dlmpc` section of `s`, as its kind reads it.
fn dlmpc(s: &scenario::Scenario) -> DlmpcSection {
    let plugged = &s.controller;
    assert_eq!(plugged.kind.name(), "dlmpc");
    kind::decode_params(&plugged.params).expect("its own bytes")
}

#[test]
fn table_5_1_scenarios_carry_the_printed_parameters() {
    let s = load("ch5-test2-aux-noeso");
    assert_eq!((s.state_dim, s.input_dim, s.duration_ticks), (6, 3, 150));
    assert_eq!(s.input_bound_inf, 1000.0);
    let model = &s.model.model;
    assert_eq!(model.kind.name(), "auv_3dof");
    let auv: AuvSection = kind::decode_params(&model.params).expect("its own bytes");
    let (params, substeps) = auv.params().expect("valid");
    assert_eq!((params.mass, params.inertia_z, substeps), (116.0, 13.1, 10));
    let spec = dlmpc(&s);
    assert_eq!(spec.mode, DlmpcMode::Auxiliary);
    assert!(!spec.use_observer);
    assert_eq!(spec.horizon, 6);
    assert_eq!(spec.offsets()[2], (3, [-1.0, 0.0]));
    assert_eq!(
        spec.vectors().expect("valid").observer_gains,
        [5.0, 6.0, 8.0]
    );
    assert!(s
        .vessels
        .iter()
        .all(|v| v.disturbance == DisturbanceSpec::Model("ocean_current_5_31".into())));
    let t1 = load("ch5-test1-no-ca");
    assert!(t1
        .vessels
        .iter()
        .all(|v| v.disturbance == DisturbanceSpec::None));
    let spec = dlmpc(&t1);
    assert!(!spec.collision_avoidance && spec.mode == DlmpcMode::Mpc);
}

/// The companion scenarios carry `I_1.m`'s and `I_2.m`'s own settings.
#[test]
fn companion_scenarios_carry_the_scripts_settings() {
    use dlmpc::auv::Integrator;
    use dlmpc::AssumedTrajectory;
    for name in ["ch5-peer-test1-no-ca", "ch5-peer-test1-ca"] {
        let s = load(name);
        let auv: AuvSection = kind::decode_params(&s.model.model.params).expect("its own bytes");
        assert_eq!(
            (auv.integrator, auv.params().expect("valid").1),
            (Integrator::Euler, 1)
        );
        let spec = dlmpc(&s);
        assert_eq!((spec.horizon, spec.model_substeps), (4, 1));
        assert_eq!(spec.model_integrator, Integrator::Euler);
        assert_eq!(spec.assumed_trajectory, AssumedTrajectory::AsSent);
        assert!(!spec.use_observer);
        assert_eq!(spec.weight_input, vec![1e-3, 1e-3, 1e-2]);
        // 1e4 / (1 + exp(10 d - 6)): k (d - 2R) = 10 d - 6.
        assert_eq!(
            (
                spec.collision_gamma,
                spec.collision_smoothness,
                spec.safety_radius
            ),
            (1e4, 10.0, 0.3)
        );
        let speeds: Vec<f64> = s.vessels.iter().map(|v| v.initial_state[3]).collect();
        assert_eq!(speeds, vec![0.4, 0.6, 0.7]);
        for v in &s.vessels {
            assert_eq!(v.neighbours.len(), 2, "vessel {} hears the other two", v.id);
            assert_eq!(v.disturbance, DisturbanceSpec::None);
        }
        let position = spec.weight_tracking[0];
        let vectors = spec.vectors().expect("valid");
        if spec.collision_avoidance {
            assert_eq!(position, 1e3);
            assert_eq!(
                vectors.weight_formation_terminal,
                [1e3, 1e3, 1e2, 1e2, 1e2, 1e2]
            );
            assert!(!spec.collision_at_terminal);
        } else {
            assert_eq!(position, 1e4);
            assert_eq!(
                vectors.weight_formation_terminal,
                [1e4, 1e4, 0.0, 0.0, 0.0, 0.0]
            );
        }
    }
}

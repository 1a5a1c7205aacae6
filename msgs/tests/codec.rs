//! Strictness of the wire: every malformed payload is an error, never a panic.

use msgs::agent_to_agent::{Trajectory, TrajectoryStates, TrajectoryView};
use msgs::agent_to_plant::AgentToPlant;
use msgs::{decode, encode, DecodeError, VesselId, PROTOCOL_VERSION};

fn trajectory() -> Trajectory {
    Trajectory {
        sender: VesselId::new(3).expect("valid id"),
        sent_tick: 7,
        published_ns: 123_456_789,
        state_dim: 2,
        states: vec![1.0, 2.0, 3.0, 4.0],
    }
}

#[test]
fn round_trip() {
    let bytes = encode(&trajectory());
    let back: Trajectory = decode(&bytes).expect("decodes");
    assert_eq!(back, trajectory());
}

#[test]
fn trailing_bytes_are_rejected() {
    let mut bytes = encode(&trajectory());
    bytes.push(0);
    assert!(matches!(
        decode::<Trajectory>(&bytes),
        Err(DecodeError::TrailingBytes(1))
    ));
}

#[test]
fn truncated_message_is_rejected() {
    let bytes = encode(&trajectory());
    for cut in 0..bytes.len() {
        assert!(
            decode::<Trajectory>(&bytes[..cut]).is_err(),
            "accepted a cut at {cut}"
        );
    }
}

#[test]
fn stale_protocol_version_is_rejected() {
    let bytes = encode(&trajectory());
    let mut old = bincode::serde::encode_to_vec(PROTOCOL_VERSION - 1, bincode::config::standard())
        .expect("encodes");
    let header_len = bincode::serde::encode_to_vec(PROTOCOL_VERSION, bincode::config::standard())
        .expect("encodes")
        .len();
    old.extend_from_slice(&bytes[header_len..]);
    assert!(matches!(
        decode::<Trajectory>(&old),
        Err(DecodeError::Version { .. })
    ));
}

#[test]
fn nan_infinity_and_wrong_length_are_rejected() {
    for states in [
        vec![1.0, f64::NAN],
        vec![f64::INFINITY, 0.0],
        vec![1.0, 2.0, 3.0],
        vec![],
    ] {
        let bad = Trajectory {
            states,
            ..trajectory()
        };
        assert!(matches!(
            decode::<Trajectory>(&encode(&bad)),
            Err(DecodeError::Invalid(_))
        ));
    }
}

/// Every state of `trajectory` as `reader` copies it out.
fn copied_states(reader: &impl TrajectoryStates) -> Vec<Vec<f64>> {
    let (count, dim) = reader.shape();
    (0..count)
        .map(|k| {
            let mut state = vec![f64::NAN; dim];
            reader.copy_state(k, &mut state);
            state
        })
        .collect()
}

#[test]
fn a_view_reads_what_the_owned_trajectory_holds() {
    let owned = trajectory();
    let bytes = encode(&owned);
    let view: TrajectoryView = decode(&bytes).expect("decodes in place");
    assert_eq!(
        (
            view.sender,
            view.sent_tick,
            view.published_ns,
            view.state_dim
        ),
        (
            owned.sender,
            owned.sent_tick,
            owned.published_ns,
            owned.state_dim
        )
    );
    assert_eq!(view.shape(), (2, 2));
    assert_eq!(view.shape(), owned.shape());
    assert_eq!(copied_states(&view), copied_states(&owned));
    assert_eq!(copied_states(&view), vec![vec![1.0, 2.0], vec![3.0, 4.0]]);
}

#[test]
fn a_view_rejects_what_the_owned_trajectory_rejects() {
    let zero_dim = Trajectory {
        state_dim: 0,
        ..trajectory()
    };
    let mut bad: Vec<Vec<u8>> = [
        vec![1.0, f64::NAN],
        vec![f64::INFINITY, 0.0],
        vec![1.0, 2.0, 3.0],
        vec![],
    ]
    .into_iter()
    .map(|states| {
        encode(&Trajectory {
            states,
            ..trajectory()
        })
    })
    .collect();
    bad.push(encode(&zero_dim));
    // A byte string that is not whole numbers: 7 bytes where 8 make one.
    bad.push(encode(&(3u16, 7u64, 0u64, 1u32, vec![0u8; 7])));
    for bytes in bad {
        assert!(decode::<TrajectoryView>(&bytes).is_err());
        assert!(decode::<Trajectory>(&bytes).is_err());
    }
}

#[test]
fn vessel_id_zero_is_rejected_on_the_wire() {
    let bytes = encode(&(0u16, 7u64, 2u32, vec![1.0f64, 2.0]));
    assert!(decode::<Trajectory>(&bytes).is_err());
}

#[test]
fn input_sequences_must_be_rectangular_and_finite() {
    let agent = VesselId::new(1).expect("valid id");
    let ragged = AgentToPlant::Done {
        agent,
        tick: 0,
        sent_ns: 0,
        inputs: vec![vec![0.1, 0.2], vec![0.1]],
        ancillary: None,
    };
    assert!(decode::<AgentToPlant>(&encode(&ragged)).is_err());
    let nan = AgentToPlant::Done {
        agent,
        tick: 0,
        sent_ns: 0,
        inputs: vec![vec![f64::NAN]],
        ancillary: None,
    };
    assert!(decode::<AgentToPlant>(&encode(&nan)).is_err());
    let fine = AgentToPlant::Done {
        agent,
        tick: 0,
        sent_ns: 0,
        inputs: vec![vec![0.1, 0.2]],
        ancillary: None,
    };
    assert_eq!(
        decode::<AgentToPlant>(&encode(&fine)).expect("decodes"),
        fine
    );
}

#[test]
fn ancillary_plans_are_checked_on_decode() {
    use msgs::agent_to_plant::AncillaryPlan;
    let agent = VesselId::new(1).expect("valid id");
    let plan = AncillaryPlan {
        nominal_states: vec![vec![0.0, 1.0], vec![0.1, 1.0]],
        gain: vec![vec![13.0, 23.0]],
    };
    let fine = AgentToPlant::Done {
        agent,
        tick: 3,
        sent_ns: 0,
        inputs: vec![vec![2.0]],
        ancillary: Some(plan.clone()),
    };
    assert_eq!(
        decode::<AgentToPlant>(&encode(&fine)).expect("decodes"),
        fine
    );
    // A plan without its nominal input, or with a gain of the wrong width, is refused.
    let no_input = AgentToPlant::Done {
        agent,
        tick: 3,
        sent_ns: 0,
        inputs: vec![],
        ancillary: Some(plan.clone()),
    };
    assert!(decode::<AgentToPlant>(&encode(&no_input)).is_err());
    let mut wide = plan;
    wide.gain[0].push(1.0);
    let wide = AgentToPlant::Done {
        agent,
        tick: 3,
        sent_ns: 0,
        inputs: vec![vec![2.0]],
        ancillary: Some(wide),
    };
    assert!(decode::<AgentToPlant>(&encode(&wide)).is_err());
}

#[test]
fn fault_messages_are_checked_on_decode() {
    use msgs::coordinator_to_all::RunControl;
    use msgs::faults::LinkFault;
    let agent = VesselId::new(2).expect("id");
    let link = |fraction: f64| RunControl::LinkFault {
        agent,
        fault: LinkFault::Drop { fraction },
        from_tick: 3,
        until_tick: 5,
    };
    let good = link(0.5);
    assert_eq!(
        msgs::decode::<RunControl>(&msgs::encode(&good)).ok(),
        Some(good)
    );
    for bad in [1.5, -0.1, f64::NAN] {
        assert!(
            msgs::decode::<RunControl>(&msgs::encode(&link(bad))).is_err(),
            "drop fraction {bad} accepted"
        );
    }
}

proptest::proptest! {
    /// Arbitrary bytes never panic the decoder, whatever message type they are read as.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..512)) {
        let _ = decode::<Trajectory>(&bytes);
        if let Ok(view) = decode::<TrajectoryView>(&bytes) {
            let _ = copied_states(&view);
        }
        let _ = decode::<AgentToPlant>(&bytes);
        let _ = decode::<msgs::plant_to_agent::PlantTick>(&bytes);
        if let Ok(view) = decode::<msgs::plant_to_agent::PlantTickView>(&bytes) {
            for vessel in 1..=4 {
                let vessel = VesselId::new(vessel).expect("valid id");
                let _ = view.states.state_of(vessel).map(Iterator::count);
            }
        }
        let _ = decode::<msgs::coordinator_to_all::Setup>(&bytes);
        let _ = decode::<msgs::agent_to_coordinator::AgentReport>(&bytes);
        let _ = decode::<msgs::plant_to_coordinator::PlantToCoordinator>(&bytes);
    }
}

#[test]
fn a_peek_reads_the_first_fields_and_checks_the_version() {
    let bytes = encode(&trajectory());
    let (sender, sent_tick): (VesselId, u64) = msgs::peek(&bytes).expect("peeks");
    assert_eq!((sender, sent_tick), (trajectory().sender, 7));
    let mut other_version = bytes.clone();
    other_version[0] ^= 1;
    assert!(matches!(
        msgs::peek::<(VesselId, u64)>(&other_version),
        Err(DecodeError::Version { .. })
    ));
    assert!(msgs::peek::<(VesselId, u64)>(&bytes[..2]).is_err());
}

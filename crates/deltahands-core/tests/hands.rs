use deltahands_core::{preset, preset_hand, Error, Hand, HandSpec, Synergy, PRESETS};
use nalgebra::{DMatrix, DVector};

#[test]
fn paper9_projection_is_the_papers_p_up_to_column_order() {
    let hand = preset_hand("paper-9").unwrap();
    let p = hand.projection();
    assert_eq!(p.shape(), (9, 12));
    // The paper orders the columns inner legs first (leg 0 of fingers 0..3), then the
    // eight outer legs; this spec orders legs finger by finger (leg 3k + i).
    let mut perm = vec![0usize, 3, 6, 9];
    for k in 0..4 {
        perm.push(3 * k + 1);
        perm.push(3 * k + 2);
    }
    let mut paper = DMatrix::<f64>::zeros(9, 12);
    for c in 0..4 {
        paper[(0, c)] = 0.25;
    }
    for i in 0..8 {
        paper[(1 + i, 4 + i)] = 1.0;
    }
    let permuted = DMatrix::from_fn(9, 12, |r, c| p[(r, perm[c])]);
    assert!((permuted - paper).amax() < 1e-12);
}

#[test]
fn paper5_has_the_papers_incidence() {
    let spec = preset("paper-5").unwrap();
    assert_eq!(spec.num_actuators, 5);
    // D1: {A1, A5, A2} in the paper's 1-based names.
    assert_eq!(spec.fingers[0].actuators.map(|a| a + 1), [1, 5, 2]);
    // A1 drives the inner leg of every finger; every outer actuator drives two
    // neighbouring fingers.
    let c = spec.coupling_matrix();
    let users = |a: usize| {
        (0..4)
            .filter(|&k| (0..3).any(|i| c[(3 * k + i, a)] == 1.0))
            .collect::<Vec<_>>()
    };
    assert_eq!(users(0), vec![0, 1, 2, 3]);
    for a in 1..5 {
        let u = users(a);
        assert_eq!(u.len(), 2, "actuator {a}: {u:?}");
        assert!(
            u[1] - u[0] == 1 || (u[0] == 0 && u[1] == 3),
            "actuator {a}: {u:?}"
        );
    }
}

#[test]
fn every_preset_has_full_rank_and_p_c_is_identity() {
    for name in PRESETS {
        let hand = preset_hand(name).unwrap();
        let c = hand.coupling();
        assert_eq!(
            c.clone().svd(false, false).rank(1e-9),
            hand.num_actuators(),
            "{name}"
        );
        let pc = hand.projection() * c;
        assert!(
            (pc - DMatrix::identity(hand.num_actuators(), hand.num_actuators())).amax() < 1e-12
        );
    }
}

#[test]
fn toml_round_trip_for_every_preset() {
    for name in PRESETS {
        let spec = preset(name).unwrap();
        let text = spec.to_toml();
        assert_eq!(HandSpec::from_toml(&text).unwrap(), spec, "{name}:\n{text}");
        Hand::new(spec).unwrap();
    }
}

fn problems_of(spec: HandSpec) -> Vec<String> {
    match Hand::new(spec) {
        Err(Error::Config(p)) => p.into_iter().map(|p| p.field).collect(),
        other => panic!("expected a config error, got {other:?}"),
    }
}

#[test]
fn every_problem_is_reported_at_once_with_its_field() {
    let mut spec = preset("paper-9").unwrap();
    spec.geometry.link_length = -1.0;
    spec.tip.radius = 0.0;
    spec.fingers[1].actuators = [0, 0, 3];
    spec.fingers[2].actuators[2] = 11;
    let fields = problems_of(spec);
    for f in [
        "geometry.link_length",
        "tip.radius",
        "fingers[1].actuators",
        "fingers[2].actuators",
    ] {
        assert!(fields.iter().any(|x| x == f), "{f} missing from {fields:?}");
    }
}

#[test]
fn short_links_are_rejected() {
    let mut spec = preset("paper-12").unwrap();
    spec.geometry.link_length = 0.016;
    assert!(problems_of(spec).contains(&"geometry.link_length".to_string()));
}

#[test]
fn rank_deficient_coupling_is_rejected() {
    // Two actuators that always drive the same legs cannot be told apart.
    let mut spec = preset("one-finger").unwrap();
    spec.num_actuators = 2;
    spec.fingers[0].actuators = [0, 1, 1];
    assert!(problems_of(spec).contains(&"fingers[0].actuators".to_string()));
}

#[test]
fn overlapping_fingers_are_rejected() {
    let mut spec = preset("paper-12").unwrap();
    spec.fingers[1].angle = spec.fingers[0].angle + 0.1;
    assert!(problems_of(spec).contains(&"fingers[1].angle".to_string()));
}

#[test]
fn unknown_toml_fields_are_rejected_by_name() {
    let text = preset("paper-9")
        .unwrap()
        .to_toml()
        .replace("[tip]", "[tip]\ncolour = 3");
    let err = HandSpec::from_toml(&text).unwrap_err().to_string();
    assert!(err.contains("colour"), "{err}");
}

#[test]
fn unknown_preset_lists_the_allowed_names() {
    let err = preset("paper-7").unwrap_err().to_string();
    assert!(err.contains("paper-7") && err.contains("paper-9"), "{err}");
}

#[test]
fn synergies_reach_their_mid_range_on_every_four_finger_hand() {
    for hand_name in ["paper-12", "paper-9", "paper-5"] {
        let hand = preset_hand(hand_name).unwrap();
        for name in Synergy::names() {
            let syn = Synergy::by_name(name, &hand).unwrap();
            let z = vec![0.0; syn.latent_dim()];
            let t = syn.targets(&z).unwrap();
            assert_eq!(t.len(), 4);
            assert!(
                hand.finger_ik(&t).1.iter().all(|&r| r),
                "{hand_name} {name}"
            );
        }
    }
}

#[test]
fn circle_twist_turns_every_tip_the_same_way() {
    let hand = preset_hand("paper-12").unwrap();
    let syn = Synergy::by_name("circle", &hand).unwrap();
    assert!(syn.dims[1].high > 0.1, "twist range {:?}", syn.dims[1]);
    let a = syn.targets(&[0.0, 0.0, 0.0]).unwrap();
    let b = syn.targets(&[0.0, 1.0, 0.0]).unwrap();
    for (p, q) in a.iter().zip(&b) {
        let cross = p.x * q.y - p.y * q.x;
        assert!(cross > 0.0);
        assert!((p.xy().norm() - q.xy().norm()).abs() < 1e-12);
    }
    // Reachable at the extreme twist too.
    assert!(hand.finger_ik(&b).1.iter().all(|&r| r));
}

#[test]
fn linear_synergy_checks_shapes() {
    let hand = preset_hand("paper-9").unwrap();
    assert!(Synergy::linear(&hand, DMatrix::zeros(11, 2), DVector::zeros(12)).is_err());
    let s = Synergy::linear(
        &hand,
        DMatrix::identity(12, 12) * 0.001,
        DVector::from_element(12, 0.05),
    )
    .unwrap();
    assert_eq!(s.latent_dim(), 12);
    assert!(s.targets(&[2.0; 12]).is_err());
}

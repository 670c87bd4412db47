//! Objects, the contact model and the sampler: geometry with known answers, determinism
//! and independence from the thread count.

use deltahands_core::preset_hand;
use deltahands_grasp::sampling::tip_contact;
use deltahands_grasp::{evaluate, palm_poses, ycb, GraspHand, SamplingParams, OBJECTS};
use nalgebra::Vector3;

#[test]
fn objects_have_the_centre_and_rho_of_their_shapes() {
    let apple = ycb("013").unwrap();
    assert_eq!(apple.id, "013_apple");
    assert!((apple.center - Vector3::new(0.0, 0.0, 0.0375)).norm() < 1e-6);
    assert!((apple.rho - 0.0375).abs() < 1e-6);
    let cube = ycb("077_rubiks_cube").unwrap();
    assert!((cube.rho - 0.0285 * 3f64.sqrt()).abs() < 1e-6);
    let can = ycb("005").unwrap();
    assert!((can.rho - 0.033f64.hypot(0.0505)).abs() < 1e-6 && (can.top - 0.101).abs() < 1e-6);
    for id in OBJECTS {
        let o = ycb(id).unwrap();
        // rho bounds the surface: no point of the object is farther from the centre.
        assert!(o.rho > 0.0 && o.rho < 0.12, "{id}");
        let near_centre = o.center + nalgebra::Vector3::new(1e-4, 0.0, 0.0);
        assert!(
            o.nearest(&near_centre).distance < 0.0,
            "{id}: the centre is inside"
        );
        let far = o.center + Vector3::new(0.0, 0.0, o.rho + 0.01);
        assert!(o.nearest(&far).distance > 0.0, "{id}");
    }
    assert!(ycb("999_nothing").is_err());
}

#[test]
fn a_tip_stops_at_the_surface_or_on_the_table() {
    let ball = ycb("056_tennis_ball").unwrap(); // r = 32.5 mm, centre at z = 32.5 mm
    let (r, c) = (0.006, ball.center);
    let start = c + Vector3::new(0.08, 0.0, 0.0);
    let hit = tip_contact(&ball, &start, &c, r, 0.001).expect("the path crosses the ball");
    assert!(
        (hit.point - (c + Vector3::new(0.0325, 0.0, 0.0))).norm() < 1e-5,
        "{hit:?}"
    );
    assert!((hit.normal + Vector3::x()).norm() < 1e-4);
    // Stopping 0.5 mm short is within the tolerance; 2 mm short is not.
    let near = c + Vector3::new(0.0325 + r + 0.0005, 0.0, 0.0);
    assert!(tip_contact(&ball, &start, &near, r, 0.001).is_some());
    let short = c + Vector3::new(0.0325 + r + 0.002, 0.0, 0.0);
    assert!(tip_contact(&ball, &start, &short, r, 0.001).is_none());
    // A tip driven down through the table far from the ball touches only the table.
    let s = Vector3::new(0.1, 0.0, 0.02);
    assert!(tip_contact(&ball, &s, &Vector3::new(0.03, 0.0, -0.02), r, 0.001).is_none());
}

fn hand(name: &str) -> GraspHand {
    GraspHand::new(name, preset_hand(name).unwrap(), "actuators").unwrap()
}

#[test]
fn poses_follow_the_paper_and_the_open_hand_clears_small_objects() {
    let p = SamplingParams::default();
    let h = hand("paper-9");
    let apple = ycb("013").unwrap();
    let poses = palm_poses(&h, &apple, &p);
    assert_eq!(poses.len(), 80);
    assert!(poses.iter().all(|q| q.pregrasp.is_some()));
    assert!(poses.iter().all(|q| q.height <= apple.top + 1e-12));
    // The tuna can (85 mm) is wider than the open hand's tips (83 mm between them).
    let tuna = ycb("007").unwrap();
    assert!(palm_poses(&h, &tuna, &p)
        .iter()
        .all(|q| q.pregrasp.is_none()));
}

#[test]
fn sampling_is_seeded_and_independent_of_the_thread_count() {
    let p = SamplingParams::default();
    let obj = ycb("017_orange").unwrap();
    for (name, space) in [("paper-5", "actuators"), ("paper-9", "synergy:circle")] {
        let h = GraspHand::new(name, preset_hand(name).unwrap(), space).unwrap();
        let poses = palm_poses(&h, &obj, &p);
        let run = |threads: usize, seed: u64| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| evaluate(&h, &obj, &poses, &p, seed, 0..160))
        };
        let a = run(1, 7);
        assert_eq!(a, run(2, 7), "{name} {space}");
        assert_ne!(a, run(2, 8));
        let fc = a.iter().filter(|s| s.quality.force_closure).count();
        assert!(fc > 10 && fc < 160, "{name} {space}: {fc} closures of 160");
        // A chunk is the same samples as the whole run's slice.
        assert_eq!(evaluate(&h, &obj, &poses, &p, 7, 80..160), a[80..].to_vec());
    }
}

#[test]
fn bad_spaces_and_parameters_are_named() {
    let err = GraspHand::new("x", preset_hand("paper-9").unwrap(), "joints").unwrap_err();
    assert!(err.to_string().contains("space"), "{err}");
    let err = GraspHand::new("x", preset_hand("paper-9").unwrap(), "synergy:star").unwrap_err();
    assert!(err.to_string().contains("star"), "{err}");
    let p = SamplingParams {
        actuator_range: -1.0,
        ..SamplingParams::default()
    };
    assert!(p
        .check()
        .unwrap_err()
        .to_string()
        .contains("actuator_range"));
    let mut p = SamplingParams::default();
    p.metric.cone_edges = 2;
    assert!(p.check().unwrap_err().to_string().contains("cone_edges"));
}

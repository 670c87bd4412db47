//! The schedule is stable: resting, pinching, energy, long random runs, reset determinism.

use deltahands_core::preset_hand;
use deltahands_sim::scenes::{cube_world, pinch_actuators, pinch_and_lift, CubeSpec};
use deltahands_sim::{PhysicsParams, World};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

fn cube(hand: &str) -> World {
    cube_world(
        preset_hand(hand).unwrap(),
        CubeSpec::default(),
        PhysicsParams::default(),
    )
    .unwrap()
}

fn steps_for(seconds: f64) -> usize {
    (seconds / PhysicsParams::default().schedule.dt).round() as usize
}

#[test]
fn cube_resting_on_the_table_drifts_less_than_half_a_millimetre_in_10_s() {
    let mut w = cube("paper-9");
    // Hand out of the way.
    let up = Translation3::new(0.0, 0.0, 0.1) * w.palm_pose();
    w.place_palm(up);
    w.steps(steps_for(0.5));
    let start = w.object_pose(0).translation.vector;
    w.steps(steps_for(10.0));
    let end = w.object_pose(0).translation.vector;
    assert!(
        (end - start).norm() < 0.0005,
        "drift {:.3} mm",
        (end - start).norm() * 1e3
    );
    assert!(w.physics_error().is_none());
}

#[test]
fn pinched_cube_is_held_for_10_s() {
    for hand in ["paper-12", "paper-9", "paper-5"] {
        let c = CubeSpec {
            size: 0.030,
            mass: 0.030,
            friction: 0.5,
        };
        let mut w = cube(hand);
        pinch_and_lift(&mut w, c, 0.02);
        let rel = |w: &World| w.palm_pose().inverse() * w.object_pose(0);
        let z0 = w.object_pose(0).translation.z;
        assert!(
            z0 > 0.015 + 0.015,
            "{hand}: cube not lifted, at z = {:.1} mm",
            z0 * 1e3
        );
        let before = rel(&w);
        w.steps(steps_for(10.0));
        let after = rel(&w);
        let slip = (after.translation.vector - before.translation.vector).norm();
        assert!(
            slip < 0.002,
            "{hand}: cube slipped {:.2} mm in the hand",
            slip * 1e3
        );
        assert!(w.physics_error().is_none());
    }
}

fn energy(w: &World) -> f64 {
    // Kinetic energy of everything plus the cube's potential energy.
    let m = CubeSpec::default().mass;
    w.kinetic_energy() + m * 9.81 * w.object_pose(0).translation.z
}

#[test]
fn nothing_gains_energy() {
    // A cube dropped 5 mm onto the table, the hand idle above it: the energy never rises
    // above its starting value.
    let mut w = cube("paper-9");
    let up = Translation3::new(0.0, 0.0, 0.1) * w.palm_pose();
    w.place_palm(up);
    let drop = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.02),
        UnitQuaternion::from_euler_angles(0.1, 0.05, 0.3),
    );
    w.place_object(0, drop);
    let e0 = energy(&w);
    let mut max = e0;
    for _ in 0..steps_for(5.0) {
        w.steps(1);
        max = max.max(energy(&w));
    }
    assert!(max <= e0 + 1e-6, "energy rose from {e0} J to {max} J");
    // A held cube with the hand still: energy stays bounded and settles.
    let mut w = cube("paper-9");
    pinch_and_lift(&mut w, CubeSpec::default(), 0.01);
    let e1 = energy(&w);
    let mut peak: f64 = 0.0;
    for _ in 0..steps_for(5.0) {
        w.steps(1);
        peak = peak.max(energy(&w) - e1);
    }
    assert!(peak < 1e-5, "a still grasp gained {peak} J");
}

#[test]
fn no_nan_after_a_million_steps_of_random_actions() {
    let mut w = cube("paper-9");
    let hand = w.hand().clone();
    let stroke = hand.actuator_stroke().to_vec();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let home = w.snapshot();
    let palm_home = w.palm_pose();
    let mut steps = 0usize;
    let mut resets = 0;
    while steps < 1_000_000 {
        let a: Vec<f64> = stroke.iter().map(|s| rng.random_range(0.0..*s)).collect();
        w.set_actuator_targets(&a);
        if rng.random_bool(0.05) {
            // The arm moves within 1 cm of the grasp height, as a task's wrist would.
            let dz = rng.random_range(-0.01..0.01);
            w.set_palm_target(Translation3::new(0.0, 0.0, dz) * palm_home);
        }
        w.steps(5);
        steps += 5;
        let pose = w.object_pose(0);
        assert!(
            pose.translation.vector.iter().all(|v| v.is_finite()),
            "NaN at step {steps}"
        );
        for k in 0..hand.num_fingers() {
            assert!(w.tip_position(k).iter().all(|v| v.is_finite()));
            assert!(w.tip_force(k).iter().all(|v| v.is_finite()));
        }
        if let Some(e) = w.physics_error() {
            panic!("physics error after {steps} steps: {e}");
        }
        // Start over now and then (the cube may have been flicked off the table).
        if steps.is_multiple_of(20_000) {
            w.restore(&home);
            resets += 1;
        }
    }
    assert_eq!(resets, 50);
}

#[test]
fn reset_reproduces_the_trajectory_bit_for_bit() {
    let run = |w: &mut World| {
        let hand = w.hand().clone();
        let c = CubeSpec::default();
        w.set_actuator_targets(&pinch_actuators(&hand, c));
        let mut trace = Vec::new();
        for i in 0..200 {
            if i == 100 {
                let p = w.palm_pose();
                w.set_palm_target(Translation3::new(0.005, 0.0, 0.01) * p);
            }
            w.steps(1);
            let p = w.object_pose(0);
            trace.extend(p.translation.vector.iter().map(|v| v.to_bits()));
            trace.extend(p.rotation.coords.iter().map(|v| v.to_bits()));
            for k in 0..hand.num_fingers() {
                trace.extend(w.tip_force(k).iter().map(|v| v.to_bits()));
            }
        }
        trace
    };
    let mut w = cube("paper-9");
    let snap = w.snapshot();
    let first = run(&mut w);
    w.restore(&snap);
    let second = run(&mut w);
    assert_eq!(first, second);
    // A freshly built world gives the same trajectory too.
    let mut fresh = cube("paper-9");
    assert_eq!(run(&mut fresh), first);
    let _ = Vector3::<f64>::zeros();
}

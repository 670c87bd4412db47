//! The screw thread of the cap-twisting scene: sticks without load, turns above its
//! static friction and not below, lifts one pitch per turn, and lets go after its turns.

use deltahands_core::{presets, Hand};
use deltahands_sim::grasp::palm_down_at;
use deltahands_sim::scenes::{cap_on_bottle, CapSpec, CAP};
use deltahands_sim::thread::{ThreadPhase, ThreadSpec};
use deltahands_sim::{PhysicsParams, World};
use nalgebra::Vector3;

fn hand() -> Hand {
    Hand::new(presets::preset("paper-9").unwrap()).unwrap()
}

/// A cap on a fixed bottle with the hand parked 20 cm above it, out of reach.
fn cap_world(static_torque: f64, kinetic_torque: f64) -> World {
    let mut t = ThreadSpec::new(0, 1, [0.0; 3], [0.0; 3]);
    t.static_torque = static_torque;
    t.kinetic_torque = kinetic_torque;
    let scene = cap_on_bottle(CapSpec::default(), t);
    let h = hand();
    let mut w = World::new(h.clone(), &scene, PhysicsParams::default()).unwrap();
    w.place_palm(palm_down_at(&h, [0.0, 0.0], 0.3));
    w
}

fn run_torque(w: &mut World, torque: f64, seconds: f64) {
    let n = (seconds / w.params().schedule.dt) as usize;
    for _ in 0..n {
        w.push_object(CAP, Vector3::zeros(), Vector3::z() * torque);
        w.step();
    }
}

#[test]
fn cap_does_not_turn_without_contact() {
    for (s, k) in [
        (0.005, 0.003),
        (0.015, 0.010),
        (0.025, 0.020),
        (0.005, 0.005),
    ] {
        let mut w = cap_world(s, k);
        w.steps(1000); // 10 s
        let t = w.thread().unwrap();
        assert!(w.physics_error().is_none());
        assert!(
            t.angle.abs() < 1e-4,
            "static {s}: cap turned {} rad",
            t.angle
        );
        assert!(w.thread_lift().abs() < 2e-4, "lift {}", w.thread_lift());
        let (v, om) = w.object_velocity(CAP);
        assert!(v.norm() < 1e-3 && om.norm() < 1e-2, "{v:?} {om:?}");
    }
}

#[test]
fn torque_above_static_friction_turns_and_below_does_not() {
    for s in [0.005, 0.015, 0.025] {
        let mut w = cap_world(s, 0.7 * s);
        run_torque(&mut w, 0.8 * s, 2.0);
        let below = w.thread().unwrap().angle;
        assert!(
            below.abs() < 1e-3,
            "static {s}: 80% torque turned {below} rad"
        );
        let mut w = cap_world(s, 0.7 * s);
        run_torque(&mut w, 1.2 * s, 0.5);
        let above = w.thread().unwrap().angle;
        // Sliding, it turns at (tau - tau_k) / c after the one-step-late breakaway.
        let c = w.thread().unwrap().spec.viscous;
        let expect = (1.2 - 0.7) * s / c * 0.49;
        assert!(
            (above - expect).abs() < 0.1 * expect,
            "static {s}: 120% torque turned {above} rad, the friction law says {expect}"
        );
        // Closing torque meets the seat.
        let mut w = cap_world(s, 0.7 * s);
        run_torque(&mut w, -5.0 * s, 1.0);
        let closed = w.thread().unwrap().angle;
        assert!(closed > -0.02, "turned {closed} rad past the seat");
    }
}

#[test]
fn stick_slip_kinetic_below_static() {
    // Once sliding, a torque between kinetic and static keeps the cap turning.
    let (s, k) = (0.015, 0.008);
    let mut w = cap_world(s, k);
    run_torque(&mut w, 1.2 * s, 0.2);
    run_torque(&mut w, 0.5 * (s + k), 0.5);
    let t = *w.thread().unwrap();
    assert!(t.sliding && t.speed > 0.1, "stopped: {t:?}");
}

#[test]
fn one_turn_lifts_one_pitch_and_the_cap_comes_free() {
    let mut w = cap_world(0.005, 0.004);
    let pitch = w.thread().unwrap().spec.pitch;
    let tau = std::f64::consts::TAU;
    let dt = w.params().schedule.dt;
    let mut steps = 0;
    let drive = |w: &mut World| w.push_object(CAP, Vector3::zeros(), Vector3::z() * 0.006);
    while w.thread().unwrap().angle < tau && steps < 20_000 {
        drive(&mut w);
        w.step();
        steps += 1;
    }
    let t = *w.thread().unwrap();
    assert!(t.angle >= tau, "not a turn after {} s", steps as f64 * dt);
    let per_turn = w.thread_lift() / (t.angle / tau);
    assert!(
        (per_turn - pitch).abs() < 0.05 * pitch,
        "lift per turn {per_turn} m, pitch {pitch} m"
    );
    assert_eq!(t.phase, ThreadPhase::Engaged);
    // Past the free turns the thread lets go; a pull lifts the cap off the neck.
    while w.thread().unwrap().angle < t.spec.release_angle() + 0.1 && steps < 40_000 {
        drive(&mut w);
        w.step();
        steps += 1;
    }
    assert_eq!(w.thread().unwrap().phase, ThreadPhase::Released);
    let z0 = w.object_pose(CAP).translation.z;
    // Lifted by a hand's worth of pull (0.1 N against its 0.05 N weight) until 12 mm up.
    for _ in 0..200 {
        if w.object_pose(CAP).translation.z > z0 + 0.012 {
            break;
        }
        w.push_object(CAP, Vector3::z() * 0.1, Vector3::zeros());
        w.step();
    }
    assert_eq!(w.thread().unwrap().phase, ThreadPhase::Free);
    let z1 = w.object_pose(CAP).translation.z;
    assert!(z1 > z0 + 0.01, "cap rose {} m", z1 - z0);
    assert!(w.physics_error().is_none());
    // Let go, it falls back onto the neck and rests there, off the thread.
    w.steps(200);
    let p = w.object_pose(CAP).translation.vector;
    let spec = CapSpec::default();
    let bottom = p.z - 0.5 * spec.height;
    let neck_top = spec.bottle_height + spec.neck_height;
    assert!(
        (bottom - neck_top).abs() < 5e-4,
        "cap bottom at {bottom} m, neck top {neck_top} m"
    );
    assert!(p.xy().norm() < 0.01, "cap slid off to {p:?}");
}

#[test]
fn the_thread_reads_the_torque_applied() {
    // The breakaway uses the torque on the cap: an external push must read as applied.
    for it in [1usize, 4, 8] {
        let mut t = ThreadSpec::new(0, 1, [0.0; 3], [0.0; 3]);
        t.static_torque = 0.05;
        t.kinetic_torque = 0.04;
        let h = hand();
        let mut pp = PhysicsParams::default();
        pp.schedule.solver_iterations = it;
        let mut w = World::new(h.clone(), &cap_on_bottle(CapSpec::default(), t), pp).unwrap();
        w.place_palm(palm_down_at(&h, [0.0, 0.0], 0.3));
        for tau in [0.004, -0.01, 0.03] {
            for _ in 0..3 {
                w.push_object(CAP, Vector3::zeros(), Vector3::z() * tau);
                w.step();
            }
            let read = w.thread().unwrap().torque;
            assert!(
                (read.abs() - tau.abs()).abs() < 0.02 * tau.abs(),
                "{it} iterations: applied {tau}, lock read {read}"
            );
        }
    }
}

//! The largest torque the simulated paper-9 hand applies to a cap that does not turn, and
//! the cap task's friction range against it.

use deltahands_core::{presets, Hand};
use deltahands_sim::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
use deltahands_sim::scenes::{cap_on_bottle, CapSpec, CAP, SQUEEZE};
use deltahands_sim::tasks::cap::CapConfig;
use deltahands_sim::thread::ThreadSpec;
use deltahands_sim::{PhysicsParams, World};
use nalgebra::{Rotation3, Vector3};

/// Torque about the bottle axis that the fingertips' contact forces put on the cap, N m
/// (opening positive).
fn cap_torque(w: &World, cap: &CapSpec) -> f64 {
    let c = w.object_pose(CAP).translation.vector;
    (0..w.hand().num_fingers())
        .map(|k| {
            let f_on_cap = -w.tip_force(k);
            let d = w.tip_position(k) - c;
            let radial = Vector3::new(d.x, d.y, 0.0).normalize() * cap.radius;
            radial.cross(&f_on_cap).z
        })
        .sum()
}

/// Pinch the cap (held fast by a 1 N m thread) and turn the grasp ring by up to 0.6 rad;
/// the peak opening torque over the twist.
fn max_torque(hand: &str, squeeze: f64) -> f64 {
    let h = Hand::new(presets::preset(hand).unwrap()).unwrap();
    let cap = CapSpec::default();
    let mut t = ThreadSpec::new(0, 1, [0.0; 3], [0.0; 3]);
    t.static_torque = 1.0;
    t.kinetic_torque = 1.0;
    let mut w = World::new(h.clone(), &cap_on_bottle(cap, t), PhysicsParams::default()).unwrap();
    w.place_palm(palm_down_at(&h, [0.0, 0.0], cap.cap_centre_z()));
    let r = h.spec().tip.radius;
    let z = grasp_height(&h);
    let tips = ring(&h, cap.radius + r - squeeze, z);
    let mut peak: f64 = 0.0;
    for i in 0..=30 {
        // Counter-clockwise seen from above is clockwise in the palm-down hand frame.
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), -0.02 * i as f64);
        let turned: Vec<Vector3<f64>> = tips.iter().map(|p| turn * p).collect();
        w.set_actuator_targets(&actuators_for_tips(&h, &turned));
        w.steps(10);
        peak = peak.max(cap_torque(&w, &cap));
    }
    assert!(w.physics_error().is_none());
    // Held, up to the lock's jitter.
    let turned = w.thread().unwrap().angle;
    assert!(turned.abs() < 0.02, "the held cap turned {turned} rad");
    peak
}

#[test]
fn largest_static_friction_is_at_most_60_percent_of_the_paper9_torque() {
    let hand_max = max_torque("paper-9", SQUEEZE);
    let cfg = CapConfig::new(Hand::new(presets::preset("paper-9").unwrap()).unwrap());
    let drawn_max = cfg.task.static_torque[1];
    println!(
        "paper-9 max opening torque {:.1} mN m, largest static friction {:.1} mN m ({:.0}%)",
        1e3 * hand_max,
        1e3 * drawn_max,
        100.0 * drawn_max / hand_max
    );
    assert!(
        drawn_max <= 0.6 * hand_max,
        "static friction up to {drawn_max} N m, hand {hand_max} N m"
    );
}

/// A pinch that holds still does not keep turning a cap that was set sliding: once the
/// push ends, the cap stops (a trained policy once found a solver creep that turned a
/// sliding cap under still fingers; this guards against it).
#[test]
fn still_fingers_stop_a_sliding_cap() {
    let h = Hand::new(presets::preset("paper-9").unwrap()).unwrap();
    let cap = CapSpec::default();
    let mut t = ThreadSpec::new(0, 1, [0.0; 3], [0.0; 3]);
    t.static_torque = 0.0196;
    t.kinetic_torque = 0.0147;
    let mut w = World::new(h.clone(), &cap_on_bottle(cap, t), PhysicsParams::default()).unwrap();
    w.place_palm(palm_down_at(&h, [0.0, 0.0], cap.cap_centre_z()));
    // Two neighbouring fingers pressing on the cap, asymmetrically (a trained policy's pose).
    let a: Vec<f64> = [4.07, 9.59, 8.53, 17.48, 15.33, 12.59, 20.0, 8.42, 20.0]
        .iter()
        .map(|v| v * 1e-3)
        .collect();
    w.set_actuator_targets(&a);
    w.steps(500);
    assert!(
        w.tip_force(1).norm() > 0.5 && w.tip_force(2).norm() > 0.5,
        "not pinching"
    );
    // A push sets it sliding, then stops.
    for _ in 0..50 {
        w.push_object(CAP, Vector3::zeros(), Vector3::z() * 0.05);
        w.step();
    }
    let pushed = w.thread().unwrap().angle;
    assert!(pushed > 0.5, "the push did not turn it");
    // The fingers, dragged along and deflected, spring back and turn it back a little
    // (no further than it was pushed), then it sticks.
    let mut n = 0;
    while w.thread().unwrap().sliding && n < 1000 {
        w.step();
        n += 1;
    }
    assert!(
        !w.thread().unwrap().sliding,
        "still sliding 10 s after the push"
    );
    let a0 = w.thread().unwrap().angle;
    assert!(
        a0 > 0.0 && a0 <= pushed,
        "turned back from {pushed} to {a0} rad"
    );
    w.steps(200);
    let a1 = w.thread().unwrap().angle;
    assert!(
        (a1 - a0).abs() < 0.01,
        "still fingers kept the cap turning: {a0} -> {a1} rad in 2 s"
    );
}

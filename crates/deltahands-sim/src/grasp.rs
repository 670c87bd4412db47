//! Fingertip placement helpers shared by scenes, tests, benchmarks and tasks.

use deltahands_core::Hand;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::world::rpy_rotation;

/// Actuators that put each contact-tip centre at `tips[k]` (hand frame, m), through the
/// platform targets `tip - R_k * tip_offset`, hand IK and the projection; clamped to the
/// stroke.
pub fn actuators_for_tips(hand: &Hand, tips: &[Vector3<f64>]) -> Vec<f64> {
    let o = Vector3::from(hand.spec().tip.offset);
    let platforms: Vec<Vector3<f64>> = tips
        .iter()
        .enumerate()
        .map(|(k, t)| t - hand.frames()[k].rotation * o)
        .collect();
    hand.ik(&platforms)
        .expect("targets are finite and one per finger")
        .actuators
}

/// Tip centres on a ring of radius `rho` (m) about the palm axis, each on its finger's
/// layout direction, at hand-frame height `z` (m).
pub fn ring(hand: &Hand, rho: f64, z: f64) -> Vec<Vector3<f64>> {
    hand.spec()
        .fingers
        .iter()
        .map(|f| Vector3::new(rho * f.angle.cos(), rho * f.angle.sin(), z))
        .collect()
}

/// Hand-frame height of the contact-tip centres with the platform at mid stroke on the
/// finger axis: the height at which a hand grasps by default.
pub fn grasp_height(hand: &Hand) -> f64 {
    let g = hand.geometry(0);
    (g.link_length.powi(2) - g.offset().powi(2)).sqrt() + 0.5 * g.stroke + hand.spec().tip.offset[2]
}

/// The palm pose (palm down, yaw 0) that puts the grasp height at world height `z`.
pub fn palm_down_at(hand: &Hand, xy: [f64; 2], z: f64) -> Isometry3<f64> {
    let _ = hand;
    Isometry3::from_parts(
        Translation3::new(xy[0], xy[1], z + grasp_height(hand)),
        rpy_rotation([std::f64::consts::PI, 0.0, 0.0]) * UnitQuaternion::identity(),
    )
}

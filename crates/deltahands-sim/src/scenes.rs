//! Reference scenes used by the stability tests, the benchmarks and the cube task.

use deltahands_core::{Hand, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::grasp::{actuators_for_tips, palm_down_at, ring};
use crate::scene::{ObjectSpec, SceneSpec, Shape, TableSpec};
use crate::world::{PhysicsParams, World};

/// The cube of the in-hand tasks: 30 mm, 30 g.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubeSpec {
    /// Edge length, m.
    pub size: f64,
    /// kg.
    pub mass: f64,
    pub friction: f64,
}

impl Default for CubeSpec {
    fn default() -> Self {
        Self {
            size: 0.030,
            mass: 0.030,
            friction: 0.5,
        }
    }
}

/// Inward squeeze of each tip past the cube face for a pinch, m.
pub const SQUEEZE: f64 = 0.004;
/// Gap between each tip and the cube face with the hand open, m.
pub const OPEN_GAP: f64 = 0.004;

/// The table with a cube resting on it at the origin, turned 45 deg so that its faces meet
/// the fingers (which sit on the diagonals).
pub fn cube_on_table(cube: CubeSpec) -> SceneSpec {
    let half = 0.5 * cube.size;
    SceneSpec {
        table: Some(TableSpec {
            height: 0.0,
            friction: 0.5,
        }),
        objects: vec![ObjectSpec {
            shape: Shape::Box {
                half_extents: [half; 3],
            },
            mass: cube.mass,
            friction: cube.friction,
            position: [0.0, 0.0, half],
            rpy: [0.0, 0.0, std::f64::consts::FRAC_PI_4],
            fixed: false,
            kinematic: false,
        }],
    }
}

/// A palm-down hand over a cube resting on the table, the fingers open around it.
pub fn cube_world(hand: Hand, cube: CubeSpec, params: PhysicsParams) -> Result<World> {
    let half = 0.5 * cube.size;
    let scene = cube_on_table(cube);
    let mut w = World::new(hand.clone(), &scene, params)?;
    w.place_palm(palm_down_at(&hand, [0.0, 0.0], half));
    w.place_actuators(&open_actuators(&hand, cube));
    Ok(w)
}

fn tip_ring(hand: &Hand, cube: CubeSpec, inset: f64) -> Vec<f64> {
    let r = hand.spec().tip.radius;
    let z = crate::grasp::grasp_height(hand);
    actuators_for_tips(hand, &ring(hand, 0.5 * cube.size + r - inset, z))
}

/// Actuators with every tip `OPEN_GAP` outside the cube's faces.
pub fn open_actuators(hand: &Hand, cube: CubeSpec) -> Vec<f64> {
    tip_ring(hand, cube, -OPEN_GAP)
}

/// Actuators with every tip `SQUEEZE` inside the cube's faces: the compliance presses.
pub fn pinch_actuators(hand: &Hand, cube: CubeSpec) -> Vec<f64> {
    tip_ring(hand, cube, SQUEEZE)
}

/// Close the hand on the cube and lift it `lift` m off the table (about 1.5 s).
pub fn pinch_and_lift(w: &mut World, cube: CubeSpec, lift: f64) {
    let hand = w.hand().clone();
    w.set_actuator_targets(&pinch_actuators(&hand, cube));
    w.steps((0.8 / w.params().schedule.dt) as usize);
    let p = w.palm_pose();
    w.set_palm_target(Translation3::from(Vector3::new(0.0, 0.0, lift)) * p);
    w.steps((0.6 / w.params().schedule.dt) as usize);
}

/// The pose of a fixed world frame (identity), for readability at call sites.
pub fn world_frame() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::identity())
}

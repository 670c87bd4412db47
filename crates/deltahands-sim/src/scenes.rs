//! Reference scenes used by the stability tests, the benchmarks and the cube task.

use deltahands_core::{Hand, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use serde::{Deserialize, Serialize};

use crate::grasp::{actuators_for_tips, palm_down_at, ring};
use crate::scene::{ObjectSpec, Part, SceneSpec, Shape, TableSpec};
use crate::thread::ThreadSpec;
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
        thread: None,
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

/// A screw cap on a bottle: sizes of the cap-twisting scene. In the cap task's config the
/// cap's mass and friction are drawn per episode from their ranges and the free bottle is
/// a task setting, so those three fields are not part of its serde form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CapSpec {
    /// Cap radius, m (15 mm: a 30 mm cap).
    pub radius: f64,
    /// Cap height, m (15 mm).
    pub height: f64,
    /// Cap mass, kg (5 g).
    #[serde(skip)]
    pub mass: f64,
    /// Cap friction coefficient (against the TPU tips the smaller one applies).
    #[serde(skip)]
    pub friction: f64,
    /// Bottle body radius (m), height (m) and mass (kg, used when it stands free).
    pub bottle_radius: f64,
    pub bottle_height: f64,
    pub bottle_mass: f64,
    /// Neck radius (m) and height (m): the cap covers the neck when screwed home.
    pub neck_radius: f64,
    pub neck_height: f64,
    /// Gap between the seated cap and the bottle's shoulder, m.
    pub shoulder_gap: f64,
    /// The bottle stands free on the table instead of being fixed to it.
    #[serde(skip)]
    pub free_bottle: bool,
}

impl Default for CapSpec {
    fn default() -> Self {
        Self {
            radius: 0.015,
            height: 0.015,
            mass: 0.005,
            friction: 0.8,
            bottle_radius: 0.022,
            bottle_height: 0.060,
            bottle_mass: 0.300,
            neck_radius: 0.012,
            neck_height: 0.012,
            shoulder_gap: 0.002,
            free_bottle: false,
        }
    }
}

impl CapSpec {
    /// World height of the seated cap's centre, m (the table top at 0).
    pub fn cap_centre_z(&self) -> f64 {
        self.bottle_height + self.shoulder_gap + 0.5 * self.height
    }
}

/// Object indices in [`cap_on_bottle`].
pub const CAP: usize = 0;
pub const BOTTLE: usize = 1;

/// The table with a bottle standing at the origin and a cap screwed home on its neck
/// (object 0 the cap, object 1 the bottle), joined by `thread` (its object indices and
/// anchors are filled in here).
pub fn cap_on_bottle(cap: CapSpec, thread: ThreadSpec) -> SceneSpec {
    let hb = 0.5 * cap.bottle_height;
    let seat = cap.bottle_height + cap.shoulder_gap;
    // The cap's inner depth is the thread plus the skirt: it clears the neck after it.
    let mut thread = thread;
    thread.cap = CAP;
    thread.bottle = BOTTLE;
    thread.bottle_anchor = [0.0, 0.0, seat - hb];
    thread.cap_anchor = [0.0, 0.0, -0.5 * cap.height];
    thread.skirt =
        (cap.bottle_height + cap.neck_height - seat - thread.lift_at(thread.release_angle()))
            .max(0.0005);
    SceneSpec {
        table: Some(TableSpec {
            height: 0.0,
            friction: 0.5,
        }),
        objects: vec![
            ObjectSpec {
                shape: Shape::Cylinder {
                    radius: cap.radius,
                    half_height: 0.5 * cap.height,
                },
                mass: cap.mass,
                friction: cap.friction,
                position: [0.0, 0.0, cap.cap_centre_z()],
                rpy: [0.0; 3],
                fixed: false,
                kinematic: false,
            },
            ObjectSpec {
                shape: Shape::Compound {
                    parts: vec![
                        Part {
                            shape: Shape::Cylinder {
                                radius: cap.bottle_radius,
                                half_height: hb,
                            },
                            position: [0.0; 3],
                        },
                        Part {
                            shape: Shape::Cylinder {
                                radius: cap.neck_radius,
                                half_height: 0.5 * cap.neck_height,
                            },
                            position: [0.0, 0.0, hb + 0.5 * cap.neck_height],
                        },
                    ],
                },
                mass: cap.bottle_mass,
                friction: 0.6,
                position: [0.0, 0.0, hb],
                rpy: [0.0; 3],
                fixed: !cap.free_bottle,
                kinematic: false,
            },
        ],
        thread: Some(thread),
    }
}

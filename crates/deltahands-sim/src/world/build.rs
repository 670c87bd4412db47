//! Building a world: the table, the palm plate, the fingertips on their compliance
//! joints, the objects and the solver's parameters.

use deltahands_core::{Error, Hand, Problem, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::{rpy_rotation, thread_drive, Handles, PhysicsParams, Snapshot, World};
use crate::actuator::Actuator;
use crate::convert;
use crate::scene::{SceneSpec, Shape};

// Collision groups: the palm plate meets objects but not the fingertips; the fingertips
// meet objects and each other.
const GROUP_HAND: Group = Group::GROUP_1;
const GROUP_TIPS: Group = Group::GROUP_2;
const GROUP_WORLD: Group = Group::GROUP_3;

/// The parry shape of `shape` and its pose in the body frame (rapier's cylinders stand on
/// y; ours on z).
fn shared_shape(shape: &Shape) -> Result<(SharedShape, Pose)> {
    let upright = Pose::from_rotation(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
    Ok(match shape {
        Shape::Box { half_extents: h } => (
            SharedShape::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
            Pose::IDENTITY,
        ),
        Shape::Sphere { radius } => (SharedShape::ball(*radius as f32), Pose::IDENTITY),
        Shape::Cylinder {
            radius,
            half_height,
        } => (
            SharedShape::cylinder(*half_height as f32, *radius as f32),
            upright,
        ),
        Shape::Capsule {
            radius,
            half_height,
        } => (
            SharedShape::capsule_z(*half_height as f32, *radius as f32),
            Pose::IDENTITY,
        ),
        Shape::ConvexHull { points } => {
            let pts: Vec<Vector> = points
                .iter()
                .map(|p| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
                .collect();
            let hull = SharedShape::convex_hull(&pts).ok_or_else(|| {
                Error::Config(vec![Problem::new(
                    "shape.points",
                    "the points are degenerate (coplanar or repeated)",
                )])
            })?;
            (hull, Pose::IDENTITY)
        }
        Shape::Compound { parts } => {
            let mut v = Vec::with_capacity(parts.len());
            for p in parts {
                let (s, local) = shared_shape(&p.shape)?;
                let at = Pose::from_translation(convert::vec(&Vector3::from(p.position)));
                v.push((at * local, s));
            }
            (SharedShape::compound(v), Pose::IDENTITY)
        }
    })
}

/// How far the palm plate reaches beyond the finger layout's radius, m.
const PALM_MARGIN: f64 = 0.02;
/// Half the palm plate's thickness, m: it lies behind the palm frame's z = 0.
const PALM_HALF_THICKNESS: f64 = 0.005;

/// Half extents of the palm plate behind the finger bases of a hand with layout radius
/// `layout_radius` (m): a square `layout_radius + 0.02` wide each way, 10 mm thick, its
/// centre half its thickness behind the palm frame (m).
pub fn palm_plate_half(layout_radius: f64) -> [f64; 3] {
    let half = layout_radius + PALM_MARGIN;
    [half, half, PALM_HALF_THICKNESS]
}

fn collider_for(shape: &Shape) -> Result<ColliderBuilder> {
    let (s, local) = shared_shape(shape)?;
    Ok(ColliderBuilder::new(s).position(local))
}

/// The palm's pose at the hand's mount.
fn mount_pose(mount: &deltahands_core::hand::MountSpec) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(Vector3::from(mount.position)),
        rpy_rotation(mount.rpy),
    )
}

/// The finger frames in the hand frame, as isometries.
fn finger_isos(hand: &Hand) -> Vec<Isometry3<f64>> {
    hand.frames()
        .iter()
        .map(|f| {
            Isometry3::from_parts(
                Translation3::from(f.origin),
                UnitQuaternion::from_matrix(&f.rotation),
            )
        })
        .collect()
}

/// The collision groups of the table and the objects: they meet everything.
fn world_groups() -> InteractionGroups {
    InteractionGroups::new(
        GROUP_WORLD,
        GROUP_WORLD | GROUP_TIPS | GROUP_HAND,
        InteractionTestMode::And,
    )
}

/// The table: a fixed slab 1 m square and 40 mm thick whose top is at the table height.
fn add_table(
    t: &crate::scene::TableSpec,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> ColliderHandle {
    let hz = 0.02;
    let body = bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(
        0.0,
        0.0,
        (t.height - hz) as f32,
    )));
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(0.5, 0.5, hz as f32)
            .friction(t.friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .collision_groups(world_groups()),
        body,
        bodies,
    )
}

/// The palm: a kinematic body at the mount pose with the palm plate behind the finger
/// bases (10 mm thick), which meets objects but not the fingertips.
fn add_palm(
    layout_radius: f64,
    mount: &Isometry3<f64>,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> RigidBodyHandle {
    let palm =
        bodies.insert(RigidBodyBuilder::kinematic_position_based().pose(convert::pose(mount)));
    let [half, _, hz] = palm_plate_half(layout_radius).map(|v| v as f32);
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(half, half, hz)
            .translation(Vector::new(0.0, 0.0, -hz))
            .collision_groups(InteractionGroups::new(
                GROUP_HAND,
                GROUP_WORLD,
                InteractionTestMode::And,
            )),
        palm,
        bodies,
    );
    palm
}

/// The fingertips and their joints to the palm.
struct Tips {
    bodies: Vec<RigidBodyHandle>,
    colliders: Vec<ColliderHandle>,
    joints: Vec<ImpulseJointHandle>,
}

/// Each finger's tip at its FK pose with the actuators at 0: a dynamic body (the platform,
/// its mass at the platform centre with inertia `tip_inertia`) carrying the contact
/// sphere, on a six-axis joint to the palm whose linear motors are force-based (the
/// compliance springs) and whose angular axes are locked (softly, in the step).
#[allow(clippy::too_many_arguments)]
fn add_tips(
    hand: &Hand,
    params: &PhysicsParams,
    mount: &Isometry3<f64>,
    palm: RigidBodyHandle,
    finger_isos: &[Isometry3<f64>],
    tip_inertia: f64,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    joints: &mut ImpulseJointSet,
) -> Tips {
    let n = hand.num_fingers();
    let start = vec![0.0; hand.num_actuators()];
    let tip = hand.spec().tip;
    let mut out = Tips {
        bodies: Vec::with_capacity(n),
        colliders: Vec::with_capacity(n),
        joints: Vec::with_capacity(n),
    };
    for (k, &frame_iso) in finger_isos.iter().enumerate() {
        let p = hand
            .geometry(k)
            .fk(&hand.finger_actuation(k, &start))
            .expect("in stroke");
        let body_pose = mount * frame_iso * Translation3::from(p);
        let body = bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(convert::pose(&body_pose))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    params.tip_mass as f32,
                    Vector::splat(tip_inertia as f32),
                ))
                .can_sleep(false),
        );
        let c = colliders.insert_with_parent(
            ColliderBuilder::ball(tip.radius as f32)
                .translation(convert::vec(&Vector3::from(tip.offset)))
                .density(0.0)
                .friction(params.tip_friction as f32)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .collision_groups(InteractionGroups::new(
                    GROUP_TIPS,
                    GROUP_WORLD | GROUP_TIPS,
                    InteractionTestMode::And,
                )),
            body,
            bodies,
        );
        let mut joint = GenericJointBuilder::new(JointAxesMask::ANG_AXES)
            .local_frame1(convert::pose(&frame_iso))
            .local_frame2(Pose::IDENTITY)
            .build();
        for axis in [JointAxis::LinX, JointAxis::LinY, JointAxis::LinZ] {
            joint.set_motor_model(axis, MotorModel::ForceBased);
        }
        let jh = joints.insert(palm, body, joint, true);
        out.bodies.push(body);
        out.colliders.push(c);
        out.joints.push(jh);
    }
    out
}

/// The scene's objects: fixed, kinematic or dynamic bodies with one collider each.
fn add_objects(
    scene: &SceneSpec,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> Result<(Vec<RigidBodyHandle>, Vec<ColliderHandle>)> {
    let mut objects = Vec::new();
    let mut object_colliders = Vec::new();
    for o in &scene.objects {
        let pose = Isometry3::from_parts(
            Translation3::from(Vector3::from(o.position)),
            rpy_rotation(o.rpy),
        );
        let builder = if o.fixed {
            RigidBodyBuilder::fixed()
        } else if o.kinematic {
            RigidBodyBuilder::kinematic_position_based()
        } else {
            RigidBodyBuilder::dynamic().can_sleep(false)
        };
        let body = bodies.insert(builder.pose(convert::pose(&pose)));
        let ch = colliders.insert_with_parent(
            collider_for(&o.shape)?
                .mass(o.mass as f32)
                .friction(o.friction as f32)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .collision_groups(world_groups()),
            body,
            bodies,
        );
        objects.push(body);
        object_colliders.push(ch);
    }
    Ok((objects, object_colliders))
}

/// rapier's solver parameters for `params`' schedule.
///
/// Contacts of light fingertips need much stiffer regularisation than rapier's game-tuned
/// default (30 / 60 Hz, mass-scaled): at 4 g and 60 Hz a tip pushing with 5 N would sink
/// several millimetres into a plate. Coulomb friction per contact point, solved in the
/// position-correcting pass too, holds a pinched cube without creep, and rapier then
/// keeps every pass's friction impulse (sensing).
fn integration_parameters(params: &PhysicsParams) -> IntegrationParameters {
    let soft = SpringCoefficients::new(params.schedule.contact_frequency as f32, 1.0);
    IntegrationParameters {
        dt: params.schedule.dt as f32,
        num_solver_iterations: params.schedule.solver_iterations,
        length_unit: params.schedule.length_unit as f32,
        contact_softness: soft,
        static_contact_softness: soft,
        friction_model: FrictionModel::Coulomb,
        friction_in_bias_pass: true,
        ..Default::default()
    }
}

impl World {
    /// Build a world. Every problem with the scene or parameters is reported at once.
    ///
    /// The rapier sets are filled in a fixed order (their handles, and so the solver's
    /// order, follow it): the table, the palm, each fingertip and its joint, the objects,
    /// then the extra bodies' (the screw thread's nut and joints).
    pub fn new(hand: Hand, scene: &SceneSpec, params: PhysicsParams) -> Result<World> {
        let mut problems = scene.problems();
        problems.extend(params.problems());
        if !problems.is_empty() {
            return Err(Error::Config(problems));
        }
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut joints = ImpulseJointSet::new();
        let spec = hand.spec();
        let mount = mount_pose(&spec.mount);
        let table_collider = scene
            .table
            .as_ref()
            .map(|t| add_table(t, &mut bodies, &mut colliders));
        let palm = add_palm(spec.layout.radius, &mount, &mut bodies, &mut colliders);
        let n = hand.num_fingers();
        let m = hand.num_actuators();
        let finger_isos = finger_isos(&hand);
        // The mass sits at the platform centre, where the legs hold it; the contact
        // sphere is offset from it, so a tip load tilts the platform.
        let tip = spec.tip;
        let tip_inertia = params.tip_mass
            * (Vector3::from(tip.offset).norm_squared() + 0.4 * tip.radius * tip.radius);
        let tips = add_tips(
            &hand,
            &params,
            &mount,
            palm,
            &finger_isos,
            tip_inertia,
            &mut bodies,
            &mut colliders,
            &mut joints,
        );
        let (objects, object_colliders) = add_objects(scene, &mut bodies, &mut colliders)?;
        let mut extras = super::Extras::default();
        extras.set(
            scene
                .thread
                .map(|t| thread_drive::attach(t, &mut bodies, &mut joints, &objects)),
        );
        let integration = integration_parameters(&params);
        let s = Snapshot {
            actuators: (0..m).map(|_| Actuator::at(0.0)).collect(),
            palm: mount,
            palm_target: mount,
            tip_force: vec![Vector3::zeros(); n],
            extras,
            ..Snapshot::new(bodies, colliders, joints)
        };
        let mut world = World {
            hand,
            params,
            s,
            h: Handles {
                palm,
                tips: tips.bodies,
                tip_colliders: tips.colliders,
                joints: tips.joints,
                objects,
                object_colliders,
                table_collider,
            },
            pipeline: PhysicsPipeline::new(),
            ccd: CCDSolver::new(),
            integration,
            steps_since_sense: 0,
            force_acc: vec![Vector3::zeros(); n],
            tip_inertia,
            finger_isos,
            hard_stops: 0,
            fk_targets: [Vector3::zeros(); deltahands_core::hand::MAX_FINGERS],
        };
        debug_assert!(m <= super::MAX_ACTUATORS);
        world.update_fingers();
        Ok(world)
    }
}

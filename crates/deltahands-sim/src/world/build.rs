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

fn collider_for(shape: &Shape) -> Result<ColliderBuilder> {
    let (s, local) = shared_shape(shape)?;
    Ok(ColliderBuilder::new(s).position(local))
}

impl World {
    /// Build a world. Every problem with the scene or parameters is reported at once.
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
        let mount = Isometry3::from_parts(
            Translation3::from(Vector3::from(spec.mount.position)),
            rpy_rotation(spec.mount.rpy),
        );
        let world_groups = InteractionGroups::new(
            GROUP_WORLD,
            GROUP_WORLD | GROUP_TIPS | GROUP_HAND,
            InteractionTestMode::And,
        );
        let mut table_collider = None;
        if let Some(t) = &scene.table {
            let hz = 0.02;
            let body = bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(
                0.0,
                0.0,
                (t.height - hz) as f32,
            )));
            table_collider = Some(
                colliders.insert_with_parent(
                    ColliderBuilder::cuboid(0.5, 0.5, hz as f32)
                        .friction(t.friction as f32)
                        .friction_combine_rule(CoefficientCombineRule::Min)
                        .collision_groups(world_groups),
                    body,
                    &mut bodies,
                ),
            );
        }
        let palm =
            bodies.insert(RigidBodyBuilder::kinematic_position_based().pose(convert::pose(&mount)));
        // The palm plate behind the finger bases, 10 mm thick; it meets objects but not tips.
        let half = (spec.layout.radius + 0.02) as f32;
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(half, half, 0.005)
                .translation(Vector::new(0.0, 0.0, -0.005))
                .collision_groups(InteractionGroups::new(
                    GROUP_HAND,
                    GROUP_WORLD,
                    InteractionTestMode::And,
                )),
            palm,
            &mut bodies,
        );
        let n = hand.num_fingers();
        let m = hand.num_actuators();
        let start = vec![0.0; m];
        let mut tips = Vec::with_capacity(n);
        let mut tip_colliders = Vec::with_capacity(n);
        let mut joint_handles = Vec::with_capacity(n);
        let tip = spec.tip;
        let finger_isos: Vec<Isometry3<f64>> = hand
            .frames()
            .iter()
            .map(|f| {
                Isometry3::from_parts(
                    Translation3::from(f.origin),
                    UnitQuaternion::from_matrix(&f.rotation),
                )
            })
            .collect();
        // The mass sits at the platform centre, where the legs hold it; the contact
        // sphere is offset from it, so a tip load tilts the platform.
        let tip_inertia = params.tip_mass
            * (Vector3::from(tip.offset).norm_squared() + 0.4 * tip.radius * tip.radius);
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
                &mut bodies,
            );
            let mut joint = GenericJointBuilder::new(JointAxesMask::ANG_AXES)
                .local_frame1(convert::pose(&frame_iso))
                .local_frame2(Pose::IDENTITY)
                .build();
            for axis in [JointAxis::LinX, JointAxis::LinY, JointAxis::LinZ] {
                joint.set_motor_model(axis, MotorModel::ForceBased);
            }
            let jh = joints.insert(palm, body, joint, true);
            tips.push(body);
            tip_colliders.push(c);
            joint_handles.push(jh);
        }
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
                    .collision_groups(world_groups),
                body,
                &mut bodies,
            );
            objects.push(body);
            object_colliders.push(ch);
        }
        let (thread_handle, thread_state) = scene
            .thread
            .map(|t| thread_drive::attach(t, &mut bodies, &mut joints, &objects))
            .unzip();
        // Contacts of light fingertips need much stiffer regularisation than rapier's
        // game-tuned default (30 / 60 Hz, mass-scaled): at 4 g and 60 Hz a tip pushing
        // with 5 N would sink several millimetres into a plate. Coulomb friction per
        // contact point, solved in the position-correcting pass too, holds a pinched cube
        // without creep, and rapier then keeps every pass's friction impulse (sensing).
        let soft = SpringCoefficients::new(params.schedule.contact_frequency as f32, 1.0);
        let integration = IntegrationParameters {
            dt: params.schedule.dt as f32,
            num_solver_iterations: params.schedule.solver_iterations,
            length_unit: params.schedule.length_unit as f32,
            contact_softness: soft,
            static_contact_softness: soft,
            friction_model: FrictionModel::Coulomb,
            friction_in_bias_pass: true,
            ..Default::default()
        };
        let actuators = (0..m).map(|_| Actuator::at(0.0)).collect();
        let mut world = World {
            hand,
            params,
            s: Snapshot {
                bodies,
                colliders,
                joints,
                multibody: MultibodyJointSet::new(),
                islands: IslandManager::new(),
                broad_phase: BroadPhaseBvh::new(),
                narrow_phase: NarrowPhase::new(),
                soft: SoftBodySet::new(),
                actuators,
                palm: mount,
                palm_target: mount,
                tip_force: vec![Vector3::zeros(); n],
                time: 0.0,
                error: None,
                thread: thread_state,
                cloth: None,
                cable: None,
            },
            h: Handles {
                palm,
                tips,
                tip_colliders,
                joints: joint_handles,
                objects,
                object_colliders,
                thread: thread_handle,
                table_collider,
            },
            pipeline: PhysicsPipeline::new(),
            ccd: CCDSolver::new(),
            integration,
            steps_since_sense: 0,
            force_acc: vec![Vector3::zeros(); n],
            tip_inertia,
            finger_isos,
            cap_push: Vector3::zeros(),
            hard_stops: 0,
            fk_targets: [Vector3::zeros(); deltahands_core::hand::MAX_FINGERS],
        };
        debug_assert!(m <= super::MAX_ACTUATORS);
        world.update_fingers();
        Ok(world)
    }
}

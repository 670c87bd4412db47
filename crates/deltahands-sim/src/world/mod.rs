//! A rapier3d world holding one DeltaHand, a table and objects.
//!
//! The palm is a kinematic body at the mount pose, moved toward a commanded pose at
//! bounded speed (as a robot arm would carry it). Each fingertip is a dynamic body (the
//! platform plus the TPU tip, a sphere at the tip offset) tied to the palm by a
//! six-axis joint whose motors are the finger's compliance: per finger-frame axis a
//! spring toward `FK(measured actuators)` with the stiffness of
//! [`crate::compliance`], capped sideways at the buckling force, and angular springs
//! against tilt. rapier solves these springs implicitly, so they stay stable at the
//! schedule's step. The links themselves are not collision shapes.

use deltahands_core::{Error, Hand, Problem, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::actuator::{Actuator, ActuatorParams};
use crate::cloth::{Cloth, TipMotion};
use crate::compliance::{ComplianceParams, FingerCompliance};
use crate::convert;
use crate::scene::{SceneSpec, Shape};
use crate::schedule::Schedule;
use crate::thread::{twist, wrap, ThreadPhase, ThreadState};

/// Physical parameters of a world; every field can be randomised per episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsParams {
    pub schedule: Schedule,
    pub actuator: ActuatorParams,
    pub compliance: ComplianceParams,
    /// Moving mass of one fingertip (platform, tip and a share of the links), kg.
    pub tip_mass: f64,
    /// Friction coefficient of the TPU tip.
    pub tip_friction: f64,
    /// Largest palm speed when its pose is commanded, m/s.
    pub palm_max_speed: f64,
    /// Largest palm angular speed, rad/s.
    pub palm_max_angular_speed: f64,
    /// Gravity along world -z, m/s^2.
    pub gravity: f64,
    /// An object farther than this from the palm is an escape (a physics error), m.
    pub escape_distance: f64,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self {
            schedule: Schedule::DEFAULT,
            actuator: ActuatorParams::default(),
            compliance: ComplianceParams::default(),
            tip_mass: 0.004,
            tip_friction: 0.8,
            palm_max_speed: 0.1,
            palm_max_angular_speed: 1.0,
            gravity: 9.81,
            escape_distance: 0.5,
        }
    }
}

impl PhysicsParams {
    pub fn problems(&self) -> Vec<Problem> {
        let mut out = Vec::new();
        let mut pos = |f: &str, v: f64| {
            if !v.is_finite() || v <= 0.0 {
                out.push(Problem::new(f, format!("must be finite and > 0, got {v}")));
            }
        };
        pos("schedule.dt", self.schedule.dt);
        pos("schedule.length_unit", self.schedule.length_unit);
        pos(
            "schedule.contact_frequency",
            self.schedule.contact_frequency,
        );
        pos("actuator.max_speed", self.actuator.max_speed);
        pos("compliance.k_axial", self.compliance.k_axial);
        pos("compliance.k_bend", self.compliance.k_bend);
        pos("compliance.theta_c", self.compliance.theta_c);
        pos("compliance.buckling_force", self.compliance.buckling_force);
        pos("compliance.tilt_stiffness", self.compliance.tilt_stiffness);
        pos("compliance.max_deflection", self.compliance.max_deflection);
        pos("tip_mass", self.tip_mass);
        pos("palm_max_speed", self.palm_max_speed);
        pos("palm_max_angular_speed", self.palm_max_angular_speed);
        pos("escape_distance", self.escape_distance);
        let mut nonneg = |f: &str, v: f64| {
            if !v.is_finite() || v < 0.0 {
                out.push(Problem::new(f, format!("must be finite and >= 0, got {v}")));
            }
        };
        nonneg("actuator.lag", self.actuator.lag);
        nonneg("compliance.damping_ratio", self.compliance.damping_ratio);
        nonneg("tip_friction", self.tip_friction);
        nonneg("gravity", self.gravity);
        if self.schedule.solver_iterations == 0 || self.schedule.solver_iterations > 64 {
            out.push(Problem::new(
                "schedule.solver_iterations",
                format!("allowed 1..=64, got {}", self.schedule.solver_iterations),
            ));
        }
        out
    }
}

/// The rapier state of a world and everything else that changes as it steps: cloning it
/// is a snapshot.
#[derive(Clone)]
pub struct Snapshot {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    joints: ImpulseJointSet,
    multibody: MultibodyJointSet,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    soft: SoftBodySet,
    actuators: Vec<Actuator>,
    palm: Isometry3<f64>,
    palm_target: Isometry3<f64>,
    tip_force: Vec<Vector3<f64>>,
    time: f64,
    error: Option<String>,
    thread: Option<ThreadState>,
    /// A cloth on the table ([`crate::cloth`]), stepped after rapier.
    cloth: Option<Cloth>,
}

struct Handles {
    palm: RigidBodyHandle,
    tips: Vec<RigidBodyHandle>,
    tip_colliders: Vec<ColliderHandle>,
    joints: Vec<ImpulseJointHandle>,
    objects: Vec<RigidBodyHandle>,
    object_colliders: Vec<ColliderHandle>,
    thread: Option<ThreadHandles>,
    table_collider: Option<ColliderHandle>,
}

/// The bodies and joints of a screw thread: the cap locked to a kinematic "nut" that this
/// module moves along the helix (so the solver sees the cap's real motion), and a joint
/// between bottle and cap that only filters their contacts while the cap is on the neck
/// (and guides it up the neck once released).
#[derive(Clone, Copy)]
struct ThreadHandles {
    nut: RigidBodyHandle,
    lock: ImpulseJointHandle,
    neck: ImpulseJointHandle,
}

pub struct World {
    hand: Hand,
    params: PhysicsParams,
    s: Snapshot,
    h: Handles,
    pipeline: PhysicsPipeline,
    ccd: CCDSolver,
    integration: IntegrationParameters,
    /// Collision group of the palm and the fingertips (they do not collide with each other's
    /// palm), and of the rest.
    steps_since_sense: usize,
    force_acc: Vec<Vector3<f64>>,
    /// Moment of inertia of a fingertip about its platform centre (its centre of mass),
    /// kg m^2.
    tip_inertia: f64,
    /// Finger frames in the hand frame, as isometries.
    finger_isos: Vec<Isometry3<f64>>,
    /// External torque pushed on a threaded cap for the next step (tests), N m.
    cap_push: Vector3<f64>,
}

/// Distance a fingertip may move along the cap's surface and still stick, m.
const CAP_SLIP: f64 = 0.0003;
/// Angular damping of a cap off its thread, 1/s.
const RELEASED_CAP_DAMPING: f32 = 10.0;
/// Largest turn of a sliding cap in one physics step, rad.
const MAX_THREAD_STEP: f64 = 0.3;

const GROUP_HAND: Group = Group::GROUP_1;
const GROUP_TIPS: Group = Group::GROUP_2;
const GROUP_WORLD: Group = Group::GROUP_3;

pub fn rpy_rotation(rpy: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

/// Total impulse of one contact point on collider 1 over the step: the normal impulse
/// and the friction impulse of every solver pass (position-correcting passes included:
/// with soft contacts they carry much of a steady load).
///
/// rapier keeps the total friction impulse in the contact's own tangent basis, which it
/// does not store, and the final pass's friction as a world vector in that same basis;
/// the basis follows from comparing the two.
fn contact_impulse(n: &Vector3<f64>, d: &ContactData) -> Vector3<f64> {
    let normal = -n * d.impulse as f64;
    let w = convert::na(d.warmstart_tangent_world);
    let last = Vector3::new(
        d.warmstart_tangent_impulse.x as f64,
        d.warmstart_tangent_impulse.y as f64,
        0.0,
    );
    let total = Vector3::new(d.tangent_impulse.x as f64, d.tangent_impulse.y as f64, 0.0);
    if last.xy().norm() < 1e-12 || w.norm() < 1e-12 {
        return normal;
    }
    let e1 = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (e1 - n * n.dot(&e1)).normalize();
    let e2 = n.cross(&e1);
    let phi = w.dot(&e2).atan2(w.dot(&e1)) - last.y.atan2(last.x);
    let t1 = e1 * phi.cos() + e2 * phi.sin();
    let t2 = n.cross(&t1);
    normal + t1 * total.x + t2 * total.y
}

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
        for k in 0..n {
            let frame = hand.frames()[k];
            let frame_iso = Isometry3::from_parts(
                Translation3::from(frame.origin),
                UnitQuaternion::from_matrix(&frame.rotation),
            );
            let p = hand
                .geometry(k)
                .fk(&hand.finger_actuation(k, &start))
                .expect("in stroke");
            let body_pose = mount * frame_iso * Translation3::from(p);
            // The mass sits at the platform centre, where the legs hold it; the contact
            // sphere is offset from it, so a tip load tilts the platform.
            let inertia = (params.tip_mass
                * (Vector3::from(tip.offset).norm_squared() + 0.4 * tip.radius * tip.radius))
                as f32;
            let body = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(convert::pose(&body_pose))
                    .additional_mass_properties(MassProperties::new(
                        Vector::ZERO,
                        params.tip_mass as f32,
                        Vector::splat(inertia),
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
        let mut thread_handle = None;
        let mut thread_state = None;
        if let Some(t) = scene.thread {
            let (bottle, cap) = (objects[t.bottle], objects[t.cap]);
            // Off the thread the cap spins on the smooth neck; a little damping (1/s) stands
            // for the neck's friction.
            bodies[cap].set_angular_damping(RELEASED_CAP_DAMPING);

            let bottle_pose = convert::na_pose(bodies[bottle].position());
            let seat = bottle_pose * Translation3::from(Vector3::from(t.bottle_anchor));
            let nut = bodies
                .insert(RigidBodyBuilder::kinematic_position_based().pose(convert::pose(&seat)));
            let lock = GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
                .local_frame2(Pose::from_translation(convert::vec(&Vector3::from(
                    t.cap_anchor,
                ))))
                .build();
            let lock = joints.insert(nut, cap, lock, true);
            let neck = GenericJointBuilder::new(JointAxesMask::empty())
                .local_frame1(Pose::from_translation(convert::vec(&Vector3::from(
                    t.bottle_anchor,
                ))))
                .local_frame2(Pose::from_translation(convert::vec(&Vector3::from(
                    t.cap_anchor,
                ))))
                .contacts_enabled(false)
                .build();
            let neck = joints.insert(bottle, cap, neck, true);
            thread_handle = Some(ThreadHandles { nut, lock, neck });
            thread_state = Some(ThreadState::new(t));
        }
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
            tip_inertia: params.tip_mass
                * (Vector3::from(tip.offset).norm_squared() + 0.4 * tip.radius * tip.radius),
            finger_isos: Vec::new(),
            cap_push: Vector3::zeros(),
        };
        world.finger_isos = (0..n)
            .map(|k| {
                let f = world.hand.frames()[k];
                Isometry3::from_parts(
                    Translation3::from(f.origin),
                    UnitQuaternion::from_matrix(&f.rotation),
                )
            })
            .collect();
        world.update_fingers();
        Ok(world)
    }

    pub fn hand(&self) -> &Hand {
        &self.hand
    }
    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }
    pub fn time(&self) -> f64 {
        self.s.time
    }

    /// Command actuator targets (m); each is clamped to its stroke, the servo's travel.
    pub fn set_actuator_targets(&mut self, targets: &[f64]) {
        let stroke = self.hand.actuator_stroke();
        for (j, (a, t)) in self.s.actuators.iter_mut().zip(targets).enumerate() {
            a.target = t.clamp(0.0, stroke[j]);
        }
    }

    /// Put the actuators at `positions` at once (a reset), targets included, and the
    /// fingertips at their FK poses at rest.
    pub fn place_actuators(&mut self, positions: &[f64]) {
        let stroke = self.hand.actuator_stroke().to_vec();
        for (j, (a, p)) in self.s.actuators.iter_mut().zip(positions).enumerate() {
            *a = Actuator::at(p.clamp(0.0, stroke[j]));
        }
        let a: Vec<f64> = self.s.actuators.iter().map(|a| a.position).collect();
        for k in 0..self.hand.num_fingers() {
            let pose =
                self.palm_pose() * self.finger_iso(k) * Translation3::from(self.fk_local(k, &a));
            let b = &mut self.s.bodies[self.h.tips[k]];
            b.set_position(convert::pose(&pose), true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
        self.update_fingers();
    }

    /// Command the palm pose (world); it moves there at bounded speed.
    pub fn set_palm_target(&mut self, target: Isometry3<f64>) {
        self.s.palm_target = target;
    }

    /// Move the palm at once (a reset); the fingertips come along, at rest.
    pub fn place_palm(&mut self, pose: Isometry3<f64>) {
        self.s.palm = pose;
        self.s.palm_target = pose;
        self.s.bodies[self.h.palm].set_position(convert::pose(&pose), true);
        let a = self.actuator_positions();
        self.place_actuators(&a);
    }

    pub fn palm_pose(&self) -> Isometry3<f64> {
        self.s.palm
    }

    /// Object i's body: set its pose and velocity (a reset).
    pub fn place_object(&mut self, i: usize, pose: Isometry3<f64>) {
        let b = &mut self.s.bodies[self.h.objects[i]];
        b.set_position(convert::pose(&pose), true);
        b.set_linvel(Vector::ZERO, true);
        b.set_angvel(Vector::ZERO, true);
    }

    #[inline]
    fn finger_iso(&self, k: usize) -> Isometry3<f64> {
        self.finger_isos[k]
    }

    fn fk_local(&self, k: usize, a: &[f64]) -> Vector3<f64> {
        self.hand
            .geometry(k)
            .fk(&self.hand.finger_actuation(k, a))
            .expect("actuators stay in stroke")
    }

    /// Force finger k's compliance applies to its tip, N (world): the spring toward
    /// `FK(measured actuators)` with its sideways part capped at the buckling force, as
    /// the joint motors apply it (without their damping).
    pub fn tip_spring_force(&self, k: usize) -> Vector3<f64> {
        let a = self.actuator_positions();
        let target = self.fk_local(k, &a);
        let p = self.platform_in_finger(k);
        let c = self.compliance(k);
        let mut f = Vector3::zeros();
        for i in 0..3 {
            f[i] = c.axes[i] * (target[i] - p[i]);
            if i < 2 {
                f[i] = f[i].clamp(-c.lateral_limit, c.lateral_limit);
            }
        }
        (self.palm_pose() * self.finger_iso(k)).rotation * f
    }

    /// Torque about the bottle axis that the fingertips touching the cap apply to it, N m,
    /// updating each tip's friction anchor on the cap. A tip passes on its spring force
    /// (quasi-static: the spring is what pushes it into what it touches). While it sticks
    /// (it has moved less than `CAP_SLIP` along the cap's surface since it last stuck), the
    /// spring's part along the surface, capped by Coulomb friction on its part into the cap;
    /// once it has slid farther, kinetic friction in the direction it slides, and the anchor
    /// is dragged along.
    fn finger_torque_on_cap(
        &self,
        spec: &crate::thread::ThreadSpec,
        anchors: &mut [Option<f64>; 6],
        cap_angle: f64,
    ) -> f64 {
        let cap = self.object_pose(spec.cap);
        let axis = cap.rotation * Vector3::z();
        let c = cap.translation.vector;
        let r_tip = self.hand.spec().tip.radius;
        let cap_c = &self.s.colliders[self.h.object_colliders[spec.cap]];
        let mu = (cap_c.friction() as f64).min(self.params.tip_friction);
        let Some(cy) = cap_c.shape().as_cylinder() else {
            return 0.0;
        };
        let (radius, half) = (cy.radius as f64, cy.half_height as f64);
        let bottle = self.object_pose(spec.bottle);
        let mut tau = 0.0;
        for (k, anchor) in anchors.iter_mut().enumerate().take(self.hand.num_fingers()) {
            let d = self.tip_position(k) - c;
            let along = d.dot(&axis);
            let radial = d - axis * along;
            let rho = radial.norm();
            let f = self.tip_spring_force(k);
            let n = if rho > 1e-9 {
                radial / rho
            } else {
                Vector3::x()
            };
            let press = -f.dot(&n);
            // Touching the cap's side (within 1 mm), at its height, pressing.
            if rho < 1e-9
                || (rho - radius - r_tip).abs() > 0.001
                || along.abs() > half + 0.5 * r_tip
                || press <= 0.0
            {
                *anchor = None;
                continue;
            }
            let t = axis.cross(&n);
            // The tip's angle on the cap, in the bottle's frame, relative to the cap's turn.
            let local = bottle.rotation.inverse() * n;
            let rel = local.y.atan2(local.x) - cap_angle;
            let ft = match *anchor {
                Some(a) if (wrap(rel - a) * radius).abs() > CAP_SLIP => {
                    let dir = wrap(rel - a).signum();
                    *anchor = Some(rel - dir * CAP_SLIP / radius);
                    mu * press * dir
                }
                Some(_) => f.dot(&t).clamp(-mu * press, mu * press),
                None => {
                    *anchor = Some(rel);
                    f.dot(&t).clamp(-mu * press, mu * press)
                }
            };
            tau += radius * ft;
        }
        tau
    }

    /// Compliance of finger k where its platform is now.
    pub fn compliance(&self, k: usize) -> FingerCompliance {
        self.params
            .compliance
            .at_position(self.hand.geometry(k), &self.platform_in_finger(k))
    }

    /// Point each fingertip's joint motors at FK(measured actuators) with the compliance
    /// of that configuration.
    fn update_fingers(&mut self) {
        let a: Vec<f64> = self.s.actuators.iter().map(|a| a.position).collect();
        let zeta = self.params.compliance.damping_ratio;
        let mass = self.params.tip_mass;
        for k in 0..self.hand.num_fingers() {
            let target = self.fk_local(k, &a);
            let c = self.compliance(k);
            let joint = self
                .s
                .joints
                .get_mut(self.h.joints[k], false)
                .expect("joint");
            let axes = [JointAxis::LinX, JointAxis::LinY, JointAxis::LinZ];
            for (i, axis) in axes.into_iter().enumerate() {
                let kk = c.axes[i];
                let d = 2.0 * zeta * (kk * mass).sqrt();
                joint
                    .data
                    .set_motor_position(axis, target[i] as f32, kk as f32, d as f32);
                let limit = if i < 2 {
                    c.lateral_limit
                } else {
                    f64::from(f32::MAX)
                };
                joint.data.set_motor_max_force(axis, limit as f32);
            }
            // Tilt: the angular axes are locked softly; rapier's softness is a spring of
            // natural frequency sqrt(k / I) on the tip's inertia about the platform centre.
            let freq = (c.tilt / self.tip_inertia).sqrt() / std::f64::consts::TAU;
            joint.data.softness = SpringCoefficients::new(freq as f32, zeta.max(0.05) as f32);
        }
    }

    fn move_palm(&mut self, dt: f64) {
        let cur = self.s.palm;
        let tgt = self.s.palm_target;
        if cur == tgt {
            self.s.bodies[self.h.palm].set_next_kinematic_position(convert::pose(&cur));
            return;
        }
        let dp = tgt.translation.vector - cur.translation.vector;
        let max = self.params.palm_max_speed * dt;
        let step = if dp.norm() > max {
            dp * (max / dp.norm())
        } else {
            dp
        };
        let dq = tgt.rotation * cur.rotation.inverse();
        let angle = dq.angle();
        let amax = self.params.palm_max_angular_speed * dt;
        let rot = if angle > amax {
            cur.rotation.slerp(&tgt.rotation, amax / angle)
        } else {
            tgt.rotation
        };
        let next = Isometry3::from_parts(Translation3::from(cur.translation.vector + step), rot);
        self.s.palm = next;
        self.s.bodies[self.h.palm].set_next_kinematic_position(convert::pose(&next));
    }

    /// One physics step of `schedule.dt`.
    pub fn step(&mut self) {
        if self.s.error.is_some() {
            return;
        }
        let _ftz = crate::denormals::FlushGuard::new();
        let dt = self.params.schedule.dt;
        let stroke = self.hand.actuator_stroke();
        for (a, s) in self.s.actuators.iter_mut().zip(stroke) {
            a.step(&self.params.actuator, *s, dt);
        }
        self.update_fingers();
        self.move_palm(dt);
        self.drive_thread();
        let cloth_starts: Vec<Vector3<f64>> = if self.s.cloth.is_some() {
            (0..self.hand.num_fingers())
                .map(|k| self.tip_position(k))
                .collect()
        } else {
            Vec::new()
        };
        let gravity = Vector::new(0.0, 0.0, -self.params.gravity as f32);
        let s = &mut self.s;
        self.pipeline.step(
            gravity,
            &self.integration,
            &mut s.islands,
            &mut s.broad_phase,
            &mut s.narrow_phase,
            &mut s.bodies,
            &mut s.colliders,
            &mut s.joints,
            &mut s.multibody,
            &mut s.soft,
            &mut self.ccd,
            &(),
            &(),
        );
        s.time += dt;
        // External pushes (tests, experiments) last one step: rapier keeps user forces
        // until they are reset.
        for &b in self.h.tips.iter().chain(&self.h.objects) {
            let body = &mut s.bodies[b];
            body.reset_forces(false);
            body.reset_torques(false);
        }
        self.track_thread(dt);
        // With a cloth, the same pass over the tips' contacts gives each tip's squeeze: its
        // normal force against the table or another tip.
        let radius = self.hand.spec().tip.radius;
        let mut motions: Vec<TipMotion> = cloth_starts
            .iter()
            .enumerate()
            .map(|(k, &start)| TipMotion {
                start,
                end: self.tip_position(k),
                radius,
                table_force: 0.0,
                tip_force: None,
            })
            .collect();
        let s = &mut self.s;
        for (k, &c) in self.h.tip_colliders.iter().enumerate() {
            let mut f = Vector3::zeros();
            for pair in s.narrow_phase.contact_pairs_with(c) {
                let mut on_first = Vector3::zeros();
                let mut normal = 0.0;
                for m in pair.solver_manifolds() {
                    let n = convert::na(m.data.normal);
                    for p in &m.points {
                        on_first += contact_impulse(&n, &p.data);
                        normal += p.data.impulse as f64;
                    }
                }
                f += if pair.collider1 == c {
                    on_first
                } else {
                    -on_first
                };
                let normal = normal / dt;
                if motions.is_empty() || normal <= 0.0 {
                    continue;
                }
                let other = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if Some(other) == self.h.table_collider {
                    motions[k].table_force += normal;
                } else if let Some(j) = self.h.tip_colliders.iter().position(|&t| t == other) {
                    if motions[k].tip_force.is_none_or(|(_, f)| f < normal) {
                        motions[k].tip_force = Some((j, normal));
                    }
                }
            }
            self.force_acc[k] += f / dt;
        }
        // The cloth follows rapier's step: each fingertip sphere sweeps from where it was to
        // where it is now.
        let g = self.params.gravity;
        if let Some(cloth) = s.cloth.as_mut() {
            cloth.step(dt, g, &motions);
        }
        self.steps_since_sense += 1;
        self.check();
    }

    /// Lay a cloth on the table (replacing any); it is part of the snapshot from now on.
    pub fn set_cloth(&mut self, cloth: Option<Cloth>) {
        self.s.cloth = cloth;
    }

    pub fn cloth(&self) -> Option<&Cloth> {
        self.s.cloth.as_ref()
    }

    /// `n` physics steps; the contact forces reported afterwards are their mean.
    pub fn steps(&mut self, n: usize) {
        for f in &mut self.force_acc {
            *f = Vector3::zeros();
        }
        self.steps_since_sense = 0;
        for _ in 0..n {
            self.step();
        }
        let d = self.steps_since_sense.max(1) as f64;
        for (o, f) in self.s.tip_force.iter_mut().zip(&self.force_acc) {
            *o = f / d;
        }
    }

    fn check(&mut self) {
        if !self.pipeline.quarantine().is_empty() {
            self.s.error = Some("rapier quarantined a body whose state went non-finite".into());
            return;
        }
        let palm = self.s.palm.translation.vector;
        let limit = self.params.escape_distance;
        if let Some(c) = &self.s.cloth {
            if !c.is_finite() {
                self.s.error = Some("non-finite cloth state".into());
                return;
            }
        }
        for &b in self.h.tips.iter().chain(&self.h.objects) {
            let body = &self.s.bodies[b];
            let p = convert::na(body.translation());
            let v = convert::na(body.linvel());
            if !p.iter().chain(v.iter()).all(|x| x.is_finite()) {
                self.s.error = Some("non-finite body state".into());
                return;
            }
            if (p - palm).norm() > limit {
                self.s.error = Some(format!(
                    "a body escaped {limit} m from the palm (at {:.3?} m, speed {:.2} m/s)",
                    p.as_slice(),
                    v.norm()
                ));
                return;
            }
        }
    }

    /// Why the world stopped, if it did: the episode must end.
    pub fn physics_error(&self) -> Option<&str> {
        self.s.error.as_deref()
    }

    /// Corrupt the state on purpose (tests of error handling).
    pub fn inject_fault(&mut self) {
        let b = &mut self.s.bodies[self.h.tips[0]];
        b.set_linvel(Vector::new(f32::NAN, 0.0, 0.0), true);
    }

    /// Measured actuator positions, m.
    pub fn actuator_positions(&self) -> Vec<f64> {
        self.s.actuators.iter().map(|a| a.position).collect()
    }
    /// Current actuator targets, m.
    pub fn actuator_targets(&self) -> Vec<f64> {
        self.s.actuators.iter().map(|a| a.target).collect()
    }

    /// Pose of fingertip body k (the platform) in the world.
    pub fn tip_body_pose(&self, k: usize) -> Isometry3<f64> {
        convert::na_pose(self.s.bodies[self.h.tips[k]].position())
    }

    /// Platform centre of finger k in its finger frame (as FK reports it).
    pub fn platform_in_finger(&self, k: usize) -> Vector3<f64> {
        let w = self.tip_body_pose(k).translation.vector;
        (self.palm_pose() * self.finger_iso(k))
            .inverse_transform_point(&w.into())
            .coords
    }

    /// Compliance deflection of finger k: platform minus FK target, finger frame, m.
    pub fn deflection(&self, k: usize) -> Vector3<f64> {
        let a = self.actuator_positions();
        self.platform_in_finger(k) - self.fk_local(k, &a)
    }

    /// Tilt of platform k relative to its finger frame, rad (rotation angle).
    pub fn tilt(&self, k: usize) -> f64 {
        let rel = (self.palm_pose() * self.finger_iso(k)).rotation.inverse()
            * self.tip_body_pose(k).rotation;
        rel.angle()
    }

    /// Centre of the contact sphere of finger k in the world.
    pub fn tip_position(&self, k: usize) -> Vector3<f64> {
        let pose = self.tip_body_pose(k);
        (pose * nalgebra::Point3::from(Vector3::from(self.hand.spec().tip.offset))).coords
    }

    /// Contact force on fingertip k, world frame, N: the mean over the last `steps` call.
    pub fn tip_force(&self, k: usize) -> Vector3<f64> {
        self.s.tip_force[k]
    }

    pub fn num_objects(&self) -> usize {
        self.h.objects.len()
    }
    pub fn object_pose(&self, i: usize) -> Isometry3<f64> {
        convert::na_pose(self.s.bodies[self.h.objects[i]].position())
    }
    pub fn object_velocity(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let b = &self.s.bodies[self.h.objects[i]];
        (convert::na(b.linvel()), convert::na(b.angvel()))
    }

    /// Apply an external force (N, world) to fingertip k for the next step only.
    pub fn push_tip(&mut self, k: usize, force: Vector3<f64>) {
        let b = &mut self.s.bodies[self.h.tips[k]];
        b.reset_forces(true);
        b.add_force(convert::vec(&force), true);
    }

    /// Apply an external force (N) and torque (N m), world frame, to object i for the
    /// next step only.
    pub fn push_object(&mut self, i: usize, force: Vector3<f64>, torque: Vector3<f64>) {
        if self.s.thread.is_some_and(|t| t.spec.cap == i) {
            self.cap_push = torque;
        }
        let b = &mut self.s.bodies[self.h.objects[i]];
        b.reset_forces(true);
        b.reset_torques(true);
        b.add_force(convert::vec(&force), true);
        b.add_torque(convert::vec(&torque), true);
    }

    /// Total kinetic energy of the dynamic bodies, J.
    pub fn kinetic_energy(&self) -> f64 {
        self.h
            .tips
            .iter()
            .chain(&self.h.objects)
            .map(|&b| {
                let body = &self.s.bodies[b];
                let v = convert::na(body.linvel());
                0.5 * body.mass() as f64 * v.norm_squared()
            })
            .sum()
    }

    pub fn snapshot(&self) -> Snapshot {
        self.s.clone()
    }

    /// Restore a snapshot taken from this world.
    pub fn restore(&mut self, snap: &Snapshot) {
        self.s.clone_from(snap);
        self.pipeline = PhysicsPipeline::new();
    }

    /// Change a box object's size, mass and friction (per-episode randomisation).
    pub fn set_object_box(
        &mut self,
        i: usize,
        half_extents: Vector3<f64>,
        mass: f64,
        friction: f64,
    ) {
        let c = &mut self.s.colliders[self.h.object_colliders[i]];
        c.set_shape(SharedShape::cuboid(
            half_extents.x as f32,
            half_extents.y as f32,
            half_extents.z as f32,
        ));
        c.set_mass(mass as f32);
        c.set_friction(friction as f32);
    }

    /// Change an object's mass (kg) and friction coefficient (per-episode randomisation).
    pub fn set_object_material(&mut self, i: usize, mass: f64, friction: f64) {
        let c = &mut self.s.colliders[self.h.object_colliders[i]];
        c.set_mass(mass as f32);
        c.set_friction(friction as f32);
    }

    /// Set the actuators (measured and target) to `actuators` and put each fingertip's
    /// contact sphere at `tips[k]` (world), at rest: a grasp whose springs are already
    /// loaded (a reset that starts in a grasp without a closing motion).
    pub fn place_grasp(&mut self, actuators: &[f64], tips: &[Vector3<f64>]) {
        let stroke = self.hand.actuator_stroke().to_vec();
        for (j, (a, p)) in self.s.actuators.iter_mut().zip(actuators).enumerate() {
            *a = Actuator::at(p.clamp(0.0, stroke[j]));
        }
        let offset = Vector3::from(self.hand.spec().tip.offset);
        for (k, t) in tips.iter().enumerate() {
            let rot = (self.palm_pose() * self.finger_iso(k)).rotation;
            let pose = Isometry3::from_parts(Translation3::from(t - rot * offset), rot);
            let b = &mut self.s.bodies[self.h.tips[k]];
            b.set_position(convert::pose(&pose), true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
        self.update_fingers();
    }

    /// The Delta links of finger k for drawing: carriage and platform-joint points of its
    /// three legs in the world (m).
    pub fn leg_points(&self, k: usize) -> [[Vector3<f64>; 2]; 3] {
        let g = self.hand.geometry(k);
        let a = self.actuator_positions();
        let fa = self.hand.finger_actuation(k, &a);
        let base = self.palm_pose() * self.finger_iso(k);
        let platform = self.tip_body_pose(k);
        std::array::from_fn(|i| {
            let u = deltahands_core::delta::leg_dir(i);
            let carriage = base * nalgebra::Point3::from(u * g.base_radius + Vector3::z() * fa[i]);
            let joint = platform * nalgebra::Point3::from(u * g.ee_radius);
            [carriage.coords, joint.coords]
        })
    }

    /// Palm target currently commanded.
    pub fn palm_target(&self) -> Isometry3<f64> {
        self.s.palm_target
    }

    /// Move a kinematic object to `pose` over the next step.
    pub fn move_kinematic_object(&mut self, i: usize, pose: Isometry3<f64>) {
        self.s.bodies[self.h.objects[i]].set_next_kinematic_position(convert::pose(&pose));
    }

    /// The thread's state, if the scene has one.
    pub fn thread(&self) -> Option<&ThreadState> {
        self.s.thread.as_ref()
    }

    /// Set the thread's friction torques, N m (per-episode randomisation).
    pub fn set_thread_friction(&mut self, static_torque: f64, kinetic_torque: f64) {
        if let Some(t) = &mut self.s.thread {
            t.spec.static_torque = static_torque;
            t.spec.kinetic_torque = kinetic_torque.min(static_torque);
        }
    }

    /// Lift of the cap's anchor above the bottle's seat along the bottle axis, m.
    pub fn thread_lift(&self) -> f64 {
        let (Some(t), Some(h)) = (&self.s.thread, self.h.thread) else {
            return 0.0;
        };
        let _ = h;
        let bottle = convert::na_pose(self.s.bodies[self.h.objects[t.spec.bottle]].position());
        let cap = convert::na_pose(self.s.bodies[self.h.objects[t.spec.cap]].position());
        let seat = bottle * nalgebra::Point3::from(Vector3::from(t.spec.bottle_anchor));
        let anchor = cap * nalgebra::Point3::from(Vector3::from(t.spec.cap_anchor));
        (anchor - seat).dot(&crate::thread::axis(&bottle.rotation))
    }

    /// Before a step: lock the cap on the helix at its commanded angle, moved by the
    /// friction law.
    fn drive_thread(&mut self) {
        let (Some(t), Some(h)) = (&mut self.s.thread, self.h.thread) else {
            return;
        };
        if t.phase != ThreadPhase::Engaged {
            return;
        }
        let spec = t.spec;
        let dt = self.params.schedule.dt;
        // The torque the fingers and any push applied to the cap last step.
        let tau = t.torque;
        if !t.sliding && tau.abs() > spec.static_torque {
            t.sliding = true;
        }
        if t.sliding {
            // Sliding, quasi-static (the cap's 1e-6 kg m^2 of inertia is neglected): it
            // turns at the speed where the applied torque balances the kinetic friction
            // plus the viscous term, tau = tau_k + c * omega.
            let excess = tau.abs() - spec.kinetic_torque;
            if excess <= 0.0 {
                t.sliding = false;
            } else {
                let step = (excess * dt / spec.viscous).min(MAX_THREAD_STEP);
                t.target += tau.signum() * step;
            }
        }
        // The seat: screwed home at 0, it does not turn closed.
        t.target = t.target.max(0.0);
        // The nut carries the cap along the helix; as a kinematic body it has the velocity
        // of this motion, which the contacts with the fingers see.
        let lift = spec.lift_at(t.target);
        let bottle = convert::na_pose(self.s.bodies[self.h.objects[spec.bottle]].position());
        let nut = bottle
            * Translation3::from(Vector3::from(spec.bottle_anchor) + Vector3::z() * lift)
            * UnitQuaternion::from_euler_angles(0.0, 0.0, t.target);
        self.s.bodies[h.nut].set_next_kinematic_position(convert::pose(&nut));

        // A free-standing bottle feels the reaction of what holds the cap (one step late).
        if self.s.bodies[self.h.objects[spec.bottle]].is_dynamic() {
            let j = self.s.joints.get(h.lock).expect("thread lock");
            let k = self.integration.num_solver_iterations as f32 / (2.0 * dt as f32);
            let rot = convert::quat(&nut.rotation);
            let f = rot * Vector::new(j.impulses[0], j.impulses[1], j.impulses[2]) * k;
            let tq = rot * Vector::new(j.impulses[3], j.impulses[4], j.impulses[5]) * k;
            let b = &mut self.s.bodies[self.h.objects[spec.bottle]];
            b.add_force_at_point(f, convert::vec(&nut.translation.vector), true);
            b.add_torque(tq, true);
        }
    }

    /// After a step: unwrap the cap angle and move through the thread's phases.
    fn track_thread(&mut self, dt: f64) {
        let Some(h) = self.h.thread else {
            return;
        };
        let Some(t) = &mut self.s.thread else {
            return;
        };
        let spec = t.spec;
        let bottle = &self.s.bodies[self.h.objects[spec.bottle]];
        let cap = &self.s.bodies[self.h.objects[spec.cap]];
        let qb = convert::na_quat(*bottle.rotation());
        let qc = convert::na_quat(*cap.rotation());
        let tw = twist(&qb, &qc);
        // The torque on the cap: the fingers' (from their compliance springs, not from
        // rapier's contact or joint impulses, whose position-correcting pass reports
        // friction that moves nothing) plus any external push.
        let pushed = self.cap_push.dot(&crate::thread::axis(&qb));
        self.cap_push = Vector3::zeros();
        let (mut anchors, cap_angle) = self.s.thread.as_ref().map_or(([None; 6], 0.0), |t| {
            (t.anchors, t.angle + wrap(tw - t.last_twist))
        });
        let fingers = self.finger_torque_on_cap(&spec, &mut anchors, cap_angle);
        let Some(t) = &mut self.s.thread else {
            return;
        };
        t.anchors = anchors;
        t.torque = if t.phase == ThreadPhase::Engaged {
            fingers + pushed
        } else {
            0.0
        };
        let d = wrap(tw - t.last_twist);
        t.last_twist = tw;
        t.angle += d;
        t.speed = d / dt;
        if t.phase == ThreadPhase::Engaged && t.angle >= spec.release_angle() {
            t.phase = ThreadPhase::Released;
            t.sliding = false;
            // Off the thread: the nut lets go; the neck guides the cap (x, y and tilt held),
            // free to turn and to rise, resting on the last thread.
            self.s
                .joints
                .get_mut(h.lock, true)
                .expect("thread lock")
                .data
                .locked_axes = JointAxesMask::empty();
            let joint = &mut self.s.joints.get_mut(h.neck, true).expect("neck").data;
            joint.locked_axes = JointAxesMask::LIN_X
                | JointAxesMask::LIN_Y
                | JointAxesMask::ANG_X
                | JointAxesMask::ANG_Y;
            let lift = spec.lift_at(spec.release_angle()) as f32;
            joint.set_limits(JointAxis::LinZ, [lift, 1.0]);
        }
        if t.phase == ThreadPhase::Released {
            let lift = {
                let bp = convert::na_pose(bottle.position());
                let cp = convert::na_pose(cap.position());
                let seat = bp * nalgebra::Point3::from(Vector3::from(spec.bottle_anchor));
                let anchor = cp * nalgebra::Point3::from(Vector3::from(spec.cap_anchor));
                (anchor - seat).dot(&crate::thread::axis(&bp.rotation))
            };
            if lift > spec.lift_at(spec.release_angle()) + spec.skirt {
                t.phase = ThreadPhase::Free;
                let joint = &mut self.s.joints.get_mut(h.neck, true).expect("neck").data;
                joint.locked_axes = JointAxesMask::empty();
                joint.limit_axes = JointAxesMask::empty();
                joint.motor_axes = JointAxesMask::empty();
                joint.contacts_enabled = true;
                // A free cap falling back onto the neck (0.5 m/s: 5 mm per step) must meet
                // it: predict its contacts 10 mm ahead (rapier's default is 0.02 mm here).
                // Only from now on: on the thread the prediction only adds contacts to solve.
                self.s.bodies[self.h.objects[spec.cap]].set_soft_ccd_prediction(0.01);
            }
        }
    }
}

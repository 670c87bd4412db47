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
//!
//! This module holds the world's state; its submodules what is done with it: `params`
//! the physical parameters, `build` the construction, `command` the commands, resets and
//! randomisation, `step` the physics step, `sense` the readings, `extras` the bodies beyond
//! rapier's (a screw thread, a cloth, a cable: one registered kind each), `thread_drive` the
//! screw thread's bodies and friction law, `snapshot` the state that steps.

mod build;
mod command;
mod extras;
mod params;
mod sense;
mod snapshot;
mod step;
mod thread_drive;

use deltahands_core::hand::MAX_FINGERS;
use deltahands_core::Hand;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

pub use build::palm_plate_half;
pub use extras::{Extra, ExtraBody, Extras, Member};
pub use params::PhysicsParams;
pub use snapshot::Snapshot;
pub use thread_drive::ScrewThread;

struct Handles {
    palm: RigidBodyHandle,
    tips: Vec<RigidBodyHandle>,
    tip_colliders: Vec<ColliderHandle>,
    joints: Vec<ImpulseJointHandle>,
    objects: Vec<RigidBodyHandle>,
    object_colliders: Vec<ColliderHandle>,
    table_collider: Option<ColliderHandle>,
}

pub struct World {
    hand: Hand,
    params: PhysicsParams,
    s: Snapshot,
    h: Handles,
    pipeline: PhysicsPipeline,
    ccd: CCDSolver,
    integration: IntegrationParameters,
    /// Physics steps since the current `steps` call began (the mean's divisor).
    steps_since_sense: usize,
    /// Contact force on each fingertip summed over those steps, N.
    force_acc: Vec<Vector3<f64>>,
    /// Moment of inertia of a fingertip about its platform centre (its centre of mass),
    /// kg m^2.
    tip_inertia: f64,
    /// Finger frames in the hand frame, as isometries.
    finger_isos: Vec<Isometry3<f64>>,
    /// Physics steps in which the compliance's hard stop moved some fingertip back
    /// (a diagnostic of this world object; not part of the snapshot).
    hard_stops: u64,
    /// Each finger's FK target (finger frame, m) as the last `update_fingers` computed it:
    /// the actuators do not move again within the step, so the hard stop reuses it.
    fk_targets: [Vector3<f64>; MAX_FINGERS],
}

/// At most three actuators drive each finger.
pub(crate) const MAX_ACTUATORS: usize = 3 * MAX_FINGERS;

/// The measured actuator positions on the stack, so that the step path does not
/// allocate (m).
#[derive(Clone, Copy)]
pub(crate) struct ActuatorPositions {
    v: [f64; MAX_ACTUATORS],
    n: usize,
}

impl std::ops::Deref for ActuatorPositions {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.v[..self.n]
    }
}

pub fn rpy_rotation(rpy: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

impl World {
    pub fn hand(&self) -> &Hand {
        &self.hand
    }
    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }

    /// Frame of finger k in the world: the palm pose times the finger's frame in the hand.
    #[inline]
    fn finger_frame(&self, k: usize) -> Isometry3<f64> {
        self.s.palm * self.finger_isos[k]
    }

    pub(crate) fn actuator_array(&self) -> ActuatorPositions {
        let mut v = [0.0; MAX_ACTUATORS];
        for (o, a) in v.iter_mut().zip(&self.s.actuators) {
            *o = a.position;
        }
        ActuatorPositions {
            v,
            n: self.s.actuators.len(),
        }
    }

    fn fk_local(&self, k: usize, a: &[f64]) -> Vector3<f64> {
        self.hand
            .geometry(k)
            .fk(&self.hand.finger_actuation(k, a))
            .expect("actuators stay in stroke")
    }
}

//! The state of a world that changes as it steps, and its save and restore.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::World;
use crate::actuator::Actuator;
use crate::cable::Cable;
use crate::cloth::Cloth;
use crate::thread::ThreadState;

/// The rapier state of a world and everything else that changes as it steps: cloning it
/// is a snapshot, serialising it (rapier's `serde-serialize`) the world part of an env's
/// saved state.
#[derive(Clone, Serialize, Deserialize)]
pub struct Snapshot {
    pub(super) bodies: RigidBodySet,
    pub(super) colliders: ColliderSet,
    pub(super) joints: ImpulseJointSet,
    pub(super) multibody: MultibodyJointSet,
    pub(super) islands: IslandManager,
    pub(super) broad_phase: BroadPhaseBvh,
    pub(super) narrow_phase: NarrowPhase,
    pub(super) soft: SoftBodySet,
    pub(super) actuators: Vec<Actuator>,
    pub(super) palm: Isometry3<f64>,
    pub(super) palm_target: Isometry3<f64>,
    pub(super) tip_force: Vec<Vector3<f64>>,
    pub(super) time: f64,
    pub(super) error: Option<String>,
    pub(super) thread: Option<ThreadState>,
    /// A cloth on the table ([`crate::cloth`]), stepped after rapier.
    pub(super) cloth: Option<Cloth>,
    /// A cable on the table ([`crate::cable`]), stepped after rapier (and the cloth).
    pub(super) cable: Option<Cable>,
}

impl World {
    pub fn snapshot(&self) -> Snapshot {
        self.s.clone()
    }

    /// Restore a snapshot taken from this world.
    pub fn restore(&mut self, snap: &Snapshot) {
        self.s.clone_from(snap);
        self.pipeline = PhysicsPipeline::new();
    }
}

//! The state of a world that changes as it steps, and its save and restore.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Extras, World};
use crate::actuator::Actuator;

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
    /// The bodies beyond rapier's (a screw thread, a cloth, a cable), in the order of
    /// their kinds' registration ([`super::extras`]).
    pub(super) extras: Extras,
}

impl Snapshot {
    /// The state of a world just built from these sets: nothing has stepped, no actuator,
    /// palm pose, tip force or extra body yet (the builder sets them).
    pub(super) fn new(
        bodies: RigidBodySet,
        colliders: ColliderSet,
        joints: ImpulseJointSet,
    ) -> Snapshot {
        Snapshot {
            bodies,
            colliders,
            joints,
            multibody: MultibodyJointSet::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            soft: SoftBodySet::new(),
            actuators: Vec::new(),
            palm: Isometry3::identity(),
            palm_target: Isometry3::identity(),
            tip_force: Vec::new(),
            time: 0.0,
            error: None,
            extras: Extras::default(),
        }
    }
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

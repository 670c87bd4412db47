//! What a caller does to a world between steps: actuator and palm targets, external
//! pushes, resets that place bodies at rest, and per-episode changes of materials.

use nalgebra::{Isometry3, Translation3, Vector3};
use rapier3d::prelude::*;

use super::World;
use crate::actuator::Actuator;
use crate::cable::Cable;
use crate::cloth::Cloth;
use crate::convert;

impl World {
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
        self.set_actuators_at(positions);
        let a = self.actuator_array();
        for k in 0..self.hand.num_fingers() {
            let pose = self.finger_frame(k) * Translation3::from(self.fk_local(k, &a));
            self.place_at_rest(self.h.tips[k], &pose);
        }
        self.update_fingers();
    }

    /// Actuators at `positions` (clamped to their strokes), targets included.
    fn set_actuators_at(&mut self, positions: &[f64]) {
        let stroke = self.hand.actuator_stroke();
        for (j, (a, p)) in self.s.actuators.iter_mut().zip(positions).enumerate() {
            *a = Actuator::at(p.clamp(0.0, stroke[j]));
        }
    }

    /// A body at `pose`, at rest.
    fn place_at_rest(&mut self, body: RigidBodyHandle, pose: &Isometry3<f64>) {
        let b = &mut self.s.bodies[body];
        b.set_position(convert::pose(pose), true);
        b.set_linvel(Vector::ZERO, true);
        b.set_angvel(Vector::ZERO, true);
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
        let a = self.actuator_array();
        self.place_actuators(&a);
    }

    /// Object i's body: set its pose and velocity (a reset).
    pub fn place_object(&mut self, i: usize, pose: Isometry3<f64>) {
        self.place_at_rest(self.h.objects[i], &pose);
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
        for b in self.s.extras.iter_mut() {
            b.pushed(i, &torque);
        }
        let b = &mut self.s.bodies[self.h.objects[i]];
        b.reset_forces(true);
        b.reset_torques(true);
        b.add_force(convert::vec(&force), true);
        b.add_torque(convert::vec(&torque), true);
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
        self.set_actuators_at(actuators);
        let offset = Vector3::from(self.hand.spec().tip.offset);
        for (k, t) in tips.iter().enumerate() {
            let rot = self.finger_frame(k).rotation;
            let pose = Isometry3::from_parts(Translation3::from(t - rot * offset), rot);
            self.place_at_rest(self.h.tips[k], &pose);
        }
        self.update_fingers();
    }

    /// Move a kinematic object to `pose` over the next step.
    pub fn move_kinematic_object(&mut self, i: usize, pose: Isometry3<f64>) {
        self.s.bodies[self.h.objects[i]].set_next_kinematic_position(convert::pose(&pose));
    }

    /// Lay a cloth on the table (replacing any); it is part of the snapshot from now on.
    pub fn set_cloth(&mut self, cloth: Option<Cloth>) {
        self.set_extra(cloth);
    }

    /// Lay a cable on the table (replacing any); it is part of the snapshot from now on.
    pub fn set_cable(&mut self, cable: Option<Cable>) {
        self.set_extra(cable);
    }

    /// Corrupt the state on purpose (tests of error handling).
    pub fn inject_fault(&mut self) {
        let b = &mut self.s.bodies[self.h.tips[0]];
        b.set_linvel(Vector::new(f32::NAN, 0.0, 0.0), true);
    }
}

//! Readings of a world: actuators, fingertip poses, deflections and contact forces,
//! objects, energy, and why it stopped.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;

use super::World;
use crate::cable::Cable;
use crate::cloth::Cloth;
use crate::compliance::FingerCompliance;
use crate::convert;
use crate::xpbd::TipMotion;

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

impl World {
    pub fn time(&self) -> f64 {
        self.s.time
    }

    pub fn palm_pose(&self) -> Isometry3<f64> {
        self.s.palm
    }

    /// Force finger k's compliance applies to its tip, N (world): the spring toward
    /// `FK(measured actuators)` with its sideways part capped at the buckling force, as
    /// the joint motors apply it (without their damping).
    pub fn tip_spring_force(&self, k: usize) -> Vector3<f64> {
        let a = self.actuator_array();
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
        self.finger_frame(k).rotation * f
    }

    /// Compliance of finger k where its platform is now.
    pub fn compliance(&self, k: usize) -> FingerCompliance {
        self.params
            .compliance
            .at_position(self.hand.geometry(k), &self.platform_in_finger(k))
    }

    pub fn cloth(&self) -> Option<&Cloth> {
        self.extra()
    }

    pub fn cable(&self) -> Option<&Cable> {
        self.extra()
    }

    /// Whether the world holds a deformable body (an extra body that follows the
    /// fingertips, such as a cloth or a cable), stepped after rapier with their motions.
    pub fn has_deformable(&self) -> bool {
        self.s.extras.iter().any(|b| b.follows_tips())
    }

    /// Substeps the deformable bodies have taken, summed over them.
    pub fn deformable_substeps(&self) -> u64 {
        self.s.extras.iter().map(|b| b.substeps()).sum()
    }

    /// Why the world stopped, if it did: the episode must end.
    pub fn physics_error(&self) -> Option<&str> {
        self.s.error.as_deref()
    }

    /// Measured actuator positions, m.
    pub fn actuator_positions(&self) -> Vec<f64> {
        self.s.actuators.iter().map(|a| a.position).collect()
    }
    /// Current actuator targets, m.
    pub fn actuator_targets(&self) -> Vec<f64> {
        self.s.actuators.iter().map(|a| a.target).collect()
    }
    /// The actuator positions and targets without a vector (m): the step path's.
    pub(crate) fn actuator_states(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.s.actuators.iter().map(|a| (a.position, a.target))
    }

    /// Pose of fingertip body k (the platform) in the world.
    pub fn tip_body_pose(&self, k: usize) -> Isometry3<f64> {
        convert::na_pose(self.s.bodies[self.h.tips[k]].position())
    }

    /// Platform centre of finger k in its finger frame (as FK reports it).
    pub fn platform_in_finger(&self, k: usize) -> Vector3<f64> {
        let w = self.tip_body_pose(k).translation.vector;
        self.finger_frame(k)
            .inverse_transform_point(&w.into())
            .coords
    }

    /// Compliance deflection of finger k: platform minus FK target, finger frame, m.
    pub fn deflection(&self, k: usize) -> Vector3<f64> {
        let a = self.actuator_array();
        self.platform_in_finger(k) - self.fk_local(k, &a)
    }

    /// Tilt of platform k relative to its finger frame, rad (rotation angle).
    pub fn tilt(&self, k: usize) -> f64 {
        let rel = self.finger_frame(k).rotation.inverse() * self.tip_body_pose(k).rotation;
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

    /// The Delta links of finger k for drawing: carriage and platform-joint points of its
    /// three legs in the world (m).
    pub fn leg_points(&self, k: usize) -> [[Vector3<f64>; 2]; 3] {
        let g = self.hand.geometry(k);
        let a = self.actuator_array();
        let fa = self.hand.finger_actuation(k, &a);
        let base = self.finger_frame(k);
        let platform = self.tip_body_pose(k);
        std::array::from_fn(|i| {
            let u = deltahands_core::delta::leg_dir(i);
            let carriage = base * nalgebra::Point3::from(u * g.base_radius + Vector3::z() * fa[i]);
            let joint = platform * nalgebra::Point3::from(u * g.ee_radius);
            [carriage.coords, joint.coords]
        })
    }

    /// Add this step's contact force on each fingertip (N, world) to the running sum; with
    /// `motions` (a deformable body), also give each tip its squeeze: the normal force against the
    /// table, and the largest against another tip.
    pub(super) fn read_tip_contacts(&mut self, dt: f64, motions: &mut [TipMotion]) {
        for (k, &c) in self.h.tip_colliders.iter().enumerate() {
            let mut f = Vector3::zeros();
            for pair in self.s.narrow_phase.contact_pairs_with(c) {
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
    }
}

//! The world's side of the screw thread ([`crate::thread`] holds its model): the nut and
//! neck joints that carry the cap, the friction law that turns it, the torque the
//! fingertips apply to it, and the phases it goes through as it comes off.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use serde::{Deserialize, Serialize};

use super::extras::ExtraBody;
use super::World;
use crate::convert;
use crate::thread::{twist, wrap, ThreadPhase, ThreadSpec, ThreadState};

/// The bodies and joints of a screw thread: the cap locked to a kinematic "nut" that this
/// module moves along the helix (so the solver sees the cap's real motion), and a joint
/// between bottle and cap that only filters their contacts while the cap is on the neck
/// (and guides it up the neck once released).
#[derive(Clone, Copy, Serialize, Deserialize)]
struct ThreadHandles {
    nut: RigidBodyHandle,
    lock: ImpulseJointHandle,
    neck: ImpulseJointHandle,
}

/// A screw thread in a world (an extra body, [`super::extras`]): its state, the bodies
/// and joints that carry the cap, and any torque pushed on the cap for the next step.
#[derive(Clone, Serialize, Deserialize)]
pub struct ScrewThread {
    /// The thread's state ([`crate::thread`]).
    pub state: ThreadState,
    handles: ThreadHandles,
    /// External torque pushed on the cap for the next step (tests), N m (not saved).
    #[serde(skip, default = "Vector3::zeros")]
    push: Vector3<f64>,
}

/// Distance a fingertip may move along the cap's surface and still stick, m.
const CAP_SLIP: f64 = 0.0003;
/// Angular damping of a cap off its thread, 1/s.
const RELEASED_CAP_DAMPING: f32 = 10.0;
/// Largest turn of a sliding cap in one physics step, rad.
const MAX_THREAD_STEP: f64 = 0.3;

/// Lift of the cap's anchor above the bottle's seat along the bottle axis, m, with the
/// bottle and the cap at these poses.
fn cap_lift(spec: &ThreadSpec, bottle: &Isometry3<f64>, cap: &Isometry3<f64>) -> f64 {
    let seat = bottle * Point3::from(Vector3::from(spec.bottle_anchor));
    let anchor = cap * Point3::from(Vector3::from(spec.cap_anchor));
    (anchor - seat).dot(&crate::thread::axis(&bottle.rotation))
}

/// Put the cap of `objects` on its thread: a kinematic nut at the bottle's seat locked to
/// the cap, and the neck joint between bottle and cap.
pub(super) fn attach(
    t: ThreadSpec,
    bodies: &mut RigidBodySet,
    joints: &mut ImpulseJointSet,
    objects: &[RigidBodyHandle],
) -> ScrewThread {
    let (bottle, cap) = (objects[t.bottle], objects[t.cap]);
    // Off the thread the cap spins on the smooth neck; a little damping (1/s) stands
    // for the neck's friction.
    bodies[cap].set_angular_damping(RELEASED_CAP_DAMPING);

    let bottle_pose = convert::na_pose(bodies[bottle].position());
    let seat = bottle_pose * Translation3::from(Vector3::from(t.bottle_anchor));
    let nut =
        bodies.insert(RigidBodyBuilder::kinematic_position_based().pose(convert::pose(&seat)));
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
    ScrewThread {
        state: ThreadState::new(t),
        handles: ThreadHandles { nut, lock, neck },
        push: Vector3::zeros(),
    }
}

impl ExtraBody for ScrewThread {
    fn before_rapier(&mut self, w: &mut World) {
        self.drive(w);
    }
    fn after_rapier(&mut self, w: &mut World, dt: f64) {
        self.track(w, dt);
    }
    fn pushed(&mut self, object: usize, torque: &Vector3<f64>) {
        if self.state.spec.cap == object {
            self.push = *torque;
        }
    }
    fn describe(&self) -> String {
        "a screw thread".into()
    }
}

impl ScrewThread {
    /// Whether `self` (decoded from a state) is this world's thread (`like`): the same
    /// objects, bodies and joints, and a valid spec (an episode draws its own sizes; the
    /// floats are scanned by the state's decoder).
    pub(crate) fn check_like(&self, like: &ScrewThread) -> Result<(), String> {
        let (a, b) = (&self.handles, &like.handles);
        let (s, t) = (&self.state.spec, &like.state.spec);
        if s.cap != t.cap
            || s.bottle != t.bottle
            || !s.problems(s.cap.max(s.bottle) + 1).is_empty()
            || a.nut != b.nut
            || a.lock != b.lock
            || a.neck != b.neck
        {
            return Err("its screw thread differs from this world's".into());
        }
        Ok(())
    }

    /// Before a step: lock the cap on the helix at its commanded angle, moved by the
    /// friction law.
    fn drive(&mut self, w: &mut World) {
        let (t, h) = (&mut self.state, self.handles);
        if t.phase != ThreadPhase::Engaged {
            return;
        }
        let spec = t.spec;
        let dt = w.params.schedule.dt;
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
        let bottle = convert::na_pose(w.s.bodies[w.h.objects[spec.bottle]].position());
        let nut = bottle
            * Translation3::from(Vector3::from(spec.bottle_anchor) + Vector3::z() * lift)
            * UnitQuaternion::from_euler_angles(0.0, 0.0, t.target);
        w.s.bodies[h.nut].set_next_kinematic_position(convert::pose(&nut));

        // A free-standing bottle feels the reaction of what holds the cap (one step late).
        if w.s.bodies[w.h.objects[spec.bottle]].is_dynamic() {
            let j = w.s.joints.get(h.lock).expect("thread lock");
            let k = w.integration.num_solver_iterations as f32 / (2.0 * dt as f32);
            let rot = convert::quat(&nut.rotation);
            let f = rot * Vector::new(j.impulses[0], j.impulses[1], j.impulses[2]) * k;
            let tq = rot * Vector::new(j.impulses[3], j.impulses[4], j.impulses[5]) * k;
            let b = &mut w.s.bodies[w.h.objects[spec.bottle]];
            b.add_force_at_point(f, convert::vec(&nut.translation.vector), true);
            b.add_torque(tq, true);
        }
    }

    /// After a step: unwrap the cap angle and move through the thread's phases.
    fn track(&mut self, w: &mut World, dt: f64) {
        let h = self.handles;
        let spec = self.state.spec;
        let bottle = &w.s.bodies[w.h.objects[spec.bottle]];
        let cap = &w.s.bodies[w.h.objects[spec.cap]];
        let qb = convert::na_quat(*bottle.rotation());
        let qc = convert::na_quat(*cap.rotation());
        let tw = twist(&qb, &qc);
        // The torque on the cap: the fingers' (from their compliance springs, not from
        // rapier's contact or joint impulses, whose position-correcting pass reports
        // friction that moves nothing) plus any external push.
        let pushed = self.push.dot(&crate::thread::axis(&qb));
        self.push = Vector3::zeros();
        let mut anchors = self.state.anchors;
        let cap_angle = self.state.angle + wrap(tw - self.state.last_twist);
        let fingers = w.finger_torque_on_cap(&spec, &mut anchors, cap_angle);
        let t = &mut self.state;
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
            w.s.joints
                .get_mut(h.lock, true)
                .expect("thread lock")
                .data
                .locked_axes = JointAxesMask::empty();
            let joint = &mut w.s.joints.get_mut(h.neck, true).expect("neck").data;
            joint.locked_axes = JointAxesMask::LIN_X
                | JointAxesMask::LIN_Y
                | JointAxesMask::ANG_X
                | JointAxesMask::ANG_Y;
            let lift = spec.lift_at(spec.release_angle()) as f32;
            joint.set_limits(JointAxis::LinZ, [lift, 1.0]);
        }
        if t.phase == ThreadPhase::Released {
            let lift = cap_lift(
                &spec,
                &convert::na_pose(bottle.position()),
                &convert::na_pose(cap.position()),
            );
            if lift > spec.lift_at(spec.release_angle()) + spec.skirt {
                t.phase = ThreadPhase::Free;
                let joint = &mut w.s.joints.get_mut(h.neck, true).expect("neck").data;
                joint.locked_axes = JointAxesMask::empty();
                joint.limit_axes = JointAxesMask::empty();
                joint.motor_axes = JointAxesMask::empty();
                joint.contacts_enabled = true;
                // A free cap falling back onto the neck (0.5 m/s: 5 mm per step) must meet
                // it: predict its contacts 10 mm ahead (rapier's default is 0.02 mm here).
                // Only from now on: on the thread the prediction only adds contacts to solve.
                w.s.bodies[w.h.objects[spec.cap]].set_soft_ccd_prediction(0.01);
            }
        }
    }
}

impl World {
    /// The thread's state, if the scene has one.
    pub fn thread(&self) -> Option<&ThreadState> {
        self.extra::<ScrewThread>().map(|t| &t.state)
    }

    /// Set the thread's friction torques, N m (per-episode randomisation).
    pub fn set_thread_friction(&mut self, static_torque: f64, kinetic_torque: f64) {
        if let Some(t) = self.s.extras.get_mut::<ScrewThread>() {
            let t = &mut t.state;
            t.spec.static_torque = static_torque;
            t.spec.kinetic_torque = kinetic_torque.min(static_torque);
        }
    }

    /// Lift of the cap's anchor above the bottle's seat along the bottle axis, m.
    pub fn thread_lift(&self) -> f64 {
        let Some(t) = self.thread() else {
            return 0.0;
        };
        cap_lift(
            &t.spec,
            &self.object_pose(t.spec.bottle),
            &self.object_pose(t.spec.cap),
        )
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
        spec: &ThreadSpec,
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
}

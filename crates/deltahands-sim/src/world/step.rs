//! The physics step: actuators and compliance springs, the palm's motion, rapier's
//! step with the extra bodies' hooks around it (the thread before and after, the
//! deformable bodies, cloth and cable, after; [`super::extras`]), and the checks that stop
//! a world gone wrong.

use nalgebra::{Isometry3, Translation3, Vector3};
use rapier3d::prelude::*;

use super::World;
use crate::convert;
use crate::xpbd::TipMotion;
use deltahands_core::hand::MAX_FINGERS;

impl World {
    /// Point each fingertip's joint motors at FK(measured actuators) with the compliance
    /// of that configuration.
    pub(super) fn update_fingers(&mut self) {
        let a = self.actuator_array();
        let zeta = self.params.compliance.damping_ratio;
        let mass = self.params.tip_mass;
        for k in 0..self.hand.num_fingers() {
            let target = self.fk_local(k, &a);
            self.fk_targets[k] = target;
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
            // A palm at rest already there is left alone: a mutable access marks it as
            // modified for rapier's next step.
            let pose = convert::pose(&cur);
            let palm = &self.s.bodies[self.h.palm];
            if *palm.next_position() != pose || *palm.position() != pose {
                self.s.bodies[self.h.palm].set_next_kinematic_position(pose);
            }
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
        self.with_extras(|b, w| b.before_rapier(w));
        // With a deformable body each fingertip's sweep over the step (on the stack: the
        // step path does not allocate).
        let n_motions = if self.has_deformable() {
            self.hand.num_fingers()
        } else {
            0
        };
        let radius = self.hand.spec().tip.radius;
        let mut motions = [TipMotion {
            start: Vector3::zeros(),
            end: Vector3::zeros(),
            radius,
            table_force: 0.0,
            tip_force: None,
        }; MAX_FINGERS];
        for (k, m) in motions[..n_motions].iter_mut().enumerate() {
            m.start = self.tip_position(k);
        }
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
        // until they are reset. Only the pushed bodies: a mutable access marks a body as
        // modified, which rapier then processes in its next step.
        for &b in self.h.tips.iter().chain(&self.h.objects) {
            let body = &s.bodies[b];
            if body.user_force() != Vector::ZERO || body.user_torque() != AngVector::ZERO {
                let body = &mut s.bodies[b];
                body.reset_forces(false);
                body.reset_torques(false);
            }
        }
        self.hard_stop();
        self.with_extras(|b, w| b.after_rapier(w, dt));
        // With a deformable body, the same pass over the tips' contacts gives each tip's
        // squeeze: its normal force against the table or another tip.
        let motions = &mut motions[..n_motions];
        for (k, m) in motions.iter_mut().enumerate() {
            m.end = self.tip_position(k);
        }
        self.read_tip_contacts(dt, motions);
        // The deformable bodies follow rapier's step: each fingertip sphere sweeps from where
        // it was to where it is now.
        let g = self.params.gravity;
        for b in self.s.extras.iter_mut() {
            b.follow_tips(dt, g, motions);
        }
        self.steps_since_sense += 1;
        self.check();
    }

    /// The compliance's hard stop: a platform farther than `max_deflection` sideways (x or
    /// y of its finger frame) from its FK target is put back on that bound, and its
    /// velocity relative to the palm loses its outward part on that axis. Without it a
    /// fingertip dragged sideways out of its finger's workspace (where the legs lie flat
    /// and support nothing, so the compliance's stiffness vanishes) is a free ball that a
    /// contact can launch away from the hand. Along the finger axis the legs' stiffness
    /// does not depend on the deflection and the spring has no force limit, so that axis
    /// needs no stop (and a rigid one would fight the table under a wrist pressing down).
    /// Within the bound it does nothing.
    fn hard_stop(&mut self) {
        let max = self.params.compliance.max_deflection;
        let palm_v = convert::na(self.s.bodies[self.h.palm].linvel());
        let mut stopped = false;
        for k in 0..self.hand.num_fingers() {
            let frame = self.finger_frame(k);
            let target = self.fk_targets[k];
            // Read-only first: a mutable access marks the body modified for rapier.
            let w = convert::na(self.s.bodies[self.h.tips[k]].translation());
            let d = frame.inverse_transform_point(&w.into()).coords - target;
            if d.x.abs() <= max && d.y.abs() <= max {
                continue;
            }
            stopped = true;
            let body = &mut self.s.bodies[self.h.tips[k]];
            let mut v = frame
                .rotation
                .inverse_transform_vector(&(convert::na(body.linvel()) - palm_v));
            for i in 0..2 {
                if (d[i] > max && v[i] > 0.0) || (d[i] < -max && v[i] < 0.0) {
                    v[i] = 0.0;
                }
            }
            let back = Vector3::new(d.x.clamp(-max, max), d.y.clamp(-max, max), d.z);
            let at = frame * nalgebra::Point3::from(target + back);
            body.set_translation(convert::vec(&at.coords), true);
            body.set_linvel(convert::vec(&(frame.rotation * v + palm_v)), true);
        }
        self.hard_stops += u64::from(stopped);
    }

    /// Physics steps in which the compliance's hard stop acted, since this world was built.
    pub fn hard_stops(&self) -> u64 {
        self.hard_stops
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
        self.find_error();
        if let Some(e) = &self.s.error {
            if std::env::var_os("DELTAHANDS_LOG_PHYSICS_ERRORS").is_some() {
                let detail = self.s.extras.iter().find_map(|b| b.error_detail());
                eprintln!(
                    "deltahands physics error: {e}{}",
                    detail.unwrap_or_default()
                );
            }
        }
    }

    fn find_error(&mut self) {
        if !self.pipeline.quarantine().is_empty() {
            self.s.error = Some("rapier quarantined a body whose state went non-finite".into());
            return;
        }
        let palm = self.s.palm.translation.vector;
        let limit = self.params.escape_distance;
        if let Some(e) = self.s.extras.iter().find_map(|b| b.error()) {
            self.s.error = Some(e);
            return;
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
}

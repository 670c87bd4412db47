//! A screw thread between a cap and its bottle: a rapier joint whose anchor follows the
//! cap's unwrapped angle, with stick-slip friction on the rotation.
//!
//! The model, and what it leaves out:
//! - **Helix.** Five axes are locked (x, y, tilt); the anchor on the bottle sits
//!   `pitch * angle / 2 pi` above the seat, so turning the cap open lifts it by one pitch
//!   per turn. The lift follows the angle kinematically: the lead's back-drive torque
//!   from an axial load (`F p / 2 pi`, under 2 mN m for 2 N at 4 mm) is dropped, which
//!   makes the thread self-locking, as real bottle threads are, and keeps pressing
//!   fingers from adding thread friction.
//! - **Friction.** While the cap is at rest its rotation is locked where it stuck, and
//!   the lock's torque (rapier's joint impulse) is read after each step: when it exceeds
//!   the static friction torque the cap breaks away (one 10 ms step late). While it
//!   slides, a velocity motor toward zero relative speed with a large damping, capped at
//!   the kinetic friction torque, brakes it; below `slip_speed` it sticks again. So the
//!   cap does not creep or spin up from solver noise, turns only above the static
//!   friction, and slides against the smaller kinetic one: stick-slip.
//!   A viscous torque `viscous * omega` (body angular damping) is added.
//! - **Seat.** At angle 0 the cap is screwed home: an angular joint limit stops it from
//!   turning closed past the seat.
//! - **Release.** After `free_turns` the thread disengages: the cap slides up the smooth
//!   neck (x, y and tilt still held, only viscous friction, resting on the last thread
//!   under gravity); once its skirt clears the neck (`skirt` above the release height) the
//!   joint lets go and the cap is a free rigid body that collides with the bottle.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The thread joining object `cap` to object `bottle` of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThreadSpec {
    /// Object index of the cap.
    pub cap: usize,
    /// Object index of the bottle (fixed or dynamic).
    pub bottle: usize,
    /// Seat point on the bottle's axis in the bottle frame, m (the cap's anchor meets it
    /// when screwed home).
    pub bottle_anchor: [f64; 3],
    /// The cap's anchor in the cap frame, m.
    pub cap_anchor: [f64; 3],
    /// Lift per turn, m (4 mm).
    pub pitch: f64,
    /// Turns after which the thread disengages (1.5).
    pub free_turns: f64,
    /// Lift beyond the release height at which the cap clears the neck, m.
    pub skirt: f64,
    /// Static friction torque, N m.
    pub static_torque: f64,
    /// Kinetic friction torque (at most the static one), N m.
    pub kinetic_torque: f64,
    /// Viscous torque per angular speed, N m s/rad.
    pub viscous: f64,
    /// Above this relative angular speed the friction is kinetic, rad/s.
    pub slip_speed: f64,
}

impl ThreadSpec {
    /// A 4 mm pitch thread, released after 1.5 turns, with the middle of the task's
    /// friction range (static 15 mN m, kinetic 10 mN m).
    pub fn new(cap: usize, bottle: usize, bottle_anchor: [f64; 3], cap_anchor: [f64; 3]) -> Self {
        Self {
            cap,
            bottle,
            bottle_anchor,
            cap_anchor,
            pitch: 0.004,
            free_turns: 1.5,
            skirt: 0.003,
            static_torque: 0.015,
            kinetic_torque: 0.010,
            viscous: 2e-5,
            slip_speed: 0.02,
        }
    }

    pub fn problems(&self, num_objects: usize) -> Vec<deltahands_core::Problem> {
        use deltahands_core::Problem;
        let mut p = Vec::new();
        if self.cap >= num_objects || self.bottle >= num_objects || self.cap == self.bottle {
            p.push(Problem::new(
                "thread.cap",
                format!(
                    "cap and bottle must be two different objects of the {num_objects} in the scene"
                ),
            ));
        }
        let mut pos = |f: &str, v: f64| {
            if !v.is_finite() || v <= 0.0 {
                p.push(Problem::new(
                    format!("thread.{f}"),
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        };
        pos("pitch", self.pitch);
        pos("free_turns", self.free_turns);
        pos("skirt", self.skirt);
        pos("slip_speed", self.slip_speed);
        for (f, v) in [
            ("static_torque", self.static_torque),
            ("kinetic_torque", self.kinetic_torque),
            ("viscous", self.viscous),
        ] {
            if !v.is_finite() || v < 0.0 {
                p.push(Problem::new(
                    format!("thread.{f}"),
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        if self.kinetic_torque > self.static_torque {
            p.push(Problem::new(
                "thread.kinetic_torque",
                "must not exceed static_torque",
            ));
        }
        p
    }

    /// Lift of the cap at unwrapped opening angle `angle` (rad) while engaged, m.
    pub fn lift_at(&self, angle: f64) -> f64 {
        self.pitch * angle.max(0.0) / std::f64::consts::TAU
    }

    /// The angle at which the thread lets go, rad.
    pub fn release_angle(&self) -> f64 {
        self.free_turns * std::f64::consts::TAU
    }
}

/// Where the cap is on its thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ThreadPhase {
    /// On the thread: helix, friction, seat.
    Engaged,
    /// Off the thread, sliding up the neck.
    Released,
    /// Clear of the neck: a free body.
    Free,
}

/// The changing state of a thread (part of a world's snapshot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThreadState {
    pub spec: ThreadSpec,
    pub phase: ThreadPhase,
    /// Unwrapped opening angle of the cap on the bottle, rad (positive opens:
    /// counter-clockwise seen from above the bottle).
    pub angle: f64,
    /// Relative twist at the last step, rad in (-pi, pi], for unwrapping.
    pub last_twist: f64,
    /// Relative angular speed about the bottle axis at the last step, rad/s.
    pub speed: f64,
    /// Whether the friction was kinetic during the last step.
    pub sliding: bool,
    /// Twist at which the cap last stuck, rad (the static friction's spring anchor).
    pub stick_twist: f64,
    /// Set at the start: the first step sticks where the cap is.
    pub phase_started: bool,
    /// Torque the static lock carried in the last step, N m (0 while sliding).
    pub torque: f64,
}

impl ThreadState {
    pub fn new(spec: ThreadSpec) -> Self {
        Self {
            spec,
            phase: ThreadPhase::Engaged,
            angle: 0.0,
            last_twist: 0.0,
            speed: 0.0,
            sliding: false,
            stick_twist: 0.0,
            phase_started: true,
            torque: 0.0,
        }
    }
}

/// Twist of `cap` relative to `bottle` about the bottle's z axis, rad in (-pi, pi].
pub fn twist(bottle: &UnitQuaternion<f64>, cap: &UnitQuaternion<f64>) -> f64 {
    let q = (bottle.inverse() * cap).into_inner();
    let t = 2.0 * q.k.atan2(q.w);
    // atan2 of the half angle gives (-2 pi, 2 pi]; fold it.
    wrap(t)
}

/// An angle wrapped to (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a.rem_euclid(t);
    if w > std::f64::consts::PI {
        w - t
    } else {
        w
    }
}

/// The bottle's axis in the world for bottle orientation `q`.
pub fn axis(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q * Vector3::z()
}

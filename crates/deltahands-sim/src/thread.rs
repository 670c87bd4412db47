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
//! - **Friction.** The cap is locked (every axis, solved in both of rapier's passes) to a
//!   kinematic nut that this module moves, so the contacts see the cap's real motion. The
//!   torque on the cap is computed from the fingers (`World::finger_torque_on_cap`: each
//!   touching tip's compliance spring force, stick or slip per tip) plus external pushes,
//!   not read from rapier, whose position-correcting pass reports friction impulses that
//!   move nothing. At rest the angle stays; when the torque exceeds the static friction the
//!   cap breaks away (one 10 ms step late) and slides quasi-statically: each step it turns
//!   by `(|tau| - tau_k) dt / c`, the speed at which the applied torque balances the kinetic
//!   friction plus the viscous term `c omega` (the cap's 1e-6 kg m^2 of inertia is
//!   neglected); when the torque falls to the kinetic friction it sticks again. Stable while
//!   `dt k / c < 2` for the fingers' torsional stiffness `k` about the cap (about 0.3 N m/rad
//!   for four paper fingers; c = 5 mN m s).
//! - **Seat.** At angle 0 the cap is screwed home: the locked angle never goes below 0.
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
    /// Viscous torque per angular speed of a sliding cap, N m s/rad (> 0: it sets how
    /// fast an excess torque turns it).
    pub viscous: f64,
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
            viscous: 5e-3,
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
        pos("viscous", self.viscous);
        for (f, v) in [
            ("static_torque", self.static_torque),
            ("kinetic_torque", self.kinetic_torque),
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    /// Whether the cap is sliding (kinetic friction) rather than stuck.
    pub sliding: bool,
    /// Unwrapped angle at which the cap is locked, rad (moved by the friction law).
    pub target: f64,
    /// Torque on the cap in the last step, N m: what fingers and pushes applied.
    pub torque: f64,
    /// Each fingertip's friction anchor on the cap: its angle relative to the cap where it
    /// last stuck, rad (None when not touching).
    pub anchors: [Option<f64>; 6],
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
            target: 0.0,
            torque: 0.0,
            anchors: [None; 6],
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

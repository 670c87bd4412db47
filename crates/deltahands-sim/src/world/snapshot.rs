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

    /// Whether `n` physics steps from `snap` (decoded from a state and checked by
    /// [`World::check_snapshot`]) runs without a panic: rapier's contact graph holds
    /// indices no cheaper check can see. The world is left as it was before the call.
    pub fn trial_steps(&mut self, snap: &Snapshot, n: usize) -> bool {
        let saved = (
            self.s.clone(),
            self.force_acc.clone(),
            self.steps_since_sense,
            self.hard_stops,
            self.fk_targets,
            self.ccd.clone(),
        );
        self.restore(snap);
        let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            for _ in 0..n {
                self.step();
            }
        }))
        .is_ok();
        let (s, f, n, h, fk, ccd) = saved;
        self.s = s;
        self.pipeline = PhysicsPipeline::new();
        self.force_acc = f;
        self.steps_since_sense = n;
        self.hard_stops = h;
        self.fk_targets = fk;
        self.ccd = ccd;
        ok
    }
}

/// Bounds on a restored snapshot's values (a state's validation, [`World::check_snapshot`]).
pub mod bounds {
    /// Every position of a body, particle or palm lies within this distance of the world
    /// origin, m (a task's error check ends an episode at 0.5 m from its place).
    pub const POSITION: f64 = 10.0;
    /// Largest linear speed of a body, m/s, and angular speed, rad/s.
    pub const SPEED: f64 = 1.0e3;
    /// Largest extent of a collider's bounding box, m.
    pub const COLLIDER_EXTENT: f64 = 2.0;
    /// Longest error message a state may carry, bytes.
    pub const ERROR_MESSAGE: usize = 1024;
    /// Nodes of the broad phase's tree per collider (a valid tree has fewer than 2).
    pub const BVH_NODES_PER_COLLIDER: usize = 4;
}

fn finite_within(v: &Vector3<f64>, bound: f64) -> bool {
    v.iter().all(|x| x.is_finite()) && v.norm() <= bound
}

fn check_pose(what: &str, p: &Pose) -> Result<(), String> {
    let q = p.rotation;
    let t = crate::convert::na(p.translation);
    let ok =
        finite_within(&t, bounds::POSITION) && q.is_finite() && (q.length() - 1.0).abs() <= 1e-3;
    if !ok {
        return Err(format!(
            "{what} is not a finite pose within {} m of the origin",
            bounds::POSITION
        ));
    }
    Ok(())
}

fn check_iso(what: &str, iso: &Isometry3<f64>) -> Result<(), String> {
    let q = iso.rotation.coords;
    if !finite_within(&iso.translation.vector, bounds::POSITION)
        || !q.iter().all(|x| x.is_finite())
        || (q.norm() - 1.0).abs() > 1e-3
    {
        return Err(format!(
            "{what} is not a finite pose within {} m of the origin",
            bounds::POSITION
        ));
    }
    Ok(())
}

impl World {
    /// Whether `snap` (decoded from bytes) can be restored into this world: the same bodies,
    /// colliders, joints, actuators and extra bodies as this world's own, every pose and
    /// speed finite and within [`bounds`], every actuator within its stroke, the broad
    /// phase's tree well formed and of bounded size. Returns what is wrong.
    ///
    /// rapier's sets are compared with `base` (the snapshot this world was built as, never
    /// one decoded from bytes), both ways and by iteration, so that an arena whose stored
    /// length disagrees with its entries is refused too.
    pub fn check_snapshot(&self, snap: &Snapshot, base: &Snapshot) -> Result<(), String> {
        let consistent = snap.bodies.len() == snap.bodies.iter().count()
            && snap.colliders.len() == snap.colliders.iter().count()
            && snap.joints.len() == snap.joints.iter().count()
            && base.bodies.iter().count() == snap.bodies.len()
            && base.colliders.iter().count() == snap.colliders.len()
            && base.joints.iter().count() == snap.joints.len();
        if !consistent {
            return Err("its bodies, colliders or joints are not this world's".into());
        }
        let me = base;
        if snap.bodies.len() != me.bodies.len() {
            return Err(format!(
                "holds {} bodies, this world {}",
                snap.bodies.len(),
                me.bodies.len()
            ));
        }
        for (h, b) in me.bodies.iter() {
            let Some(o) = snap.bodies.get(h) else {
                return Err("a body of this world is missing".into());
            };
            if o.body_type() != b.body_type() || o.colliders().len() != b.colliders().len() {
                return Err("a body differs in kind from this world's".into());
            }
            check_pose("a body", o.position())?;
            if !finite_within(&crate::convert::na(o.linvel()), bounds::SPEED)
                || !finite_within(&crate::convert::na(o.angvel()), bounds::SPEED)
                || !o.mass().is_finite()
            {
                return Err(format!(
                    "a body's speed is not finite or above {} m/s",
                    bounds::SPEED
                ));
            }
        }
        if snap.colliders.len() != me.colliders.len() {
            return Err("holds another number of colliders".into());
        }
        for (h, c) in me.colliders.iter() {
            let Some(o) = snap.colliders.get(h) else {
                return Err("a collider of this world is missing".into());
            };
            if o.parent() != c.parent() || o.shape().shape_type() != c.shape().shape_type() {
                return Err("a collider differs from this world's".into());
            }
            check_pose("a collider", o.position())?;
            let aabb = o.compute_aabb();
            let ext = crate::convert::na(aabb.maxs - aabb.mins);
            if !finite_within(&ext, bounds::COLLIDER_EXTENT) || ext.iter().any(|x| *x < 0.0) {
                return Err(format!(
                    "a collider's size is not finite or above {} m",
                    bounds::COLLIDER_EXTENT
                ));
            }
        }
        if snap.joints.len() != me.joints.len() || snap.multibody.iter().count() != 0 {
            return Err("holds another set of joints".into());
        }
        for (h, j) in me.joints.iter() {
            let Some(o) = snap.joints.get(h) else {
                return Err("a joint of this world is missing".into());
            };
            if o.body1() != j.body1() || o.body2() != j.body2() {
                return Err("a joint joins other bodies than this world's".into());
            }
        }
        let me = &self.s;
        let stroke = self.hand.actuator_stroke();
        if snap.actuators.len() != stroke.len() || snap.tip_force.len() != me.tip_force.len() {
            return Err("holds another number of actuators or fingertips".into());
        }
        for (a, s) in snap.actuators.iter().zip(stroke) {
            let ok = |x: f64| x.is_finite() && (-1e-9..=s + 1e-9).contains(&x);
            if !(ok(a.position) && ok(a.setpoint) && ok(a.target)) {
                return Err(format!("an actuator is outside its stroke (0 to {s} m)"));
            }
        }
        if !snap.tip_force.iter().all(|f| finite_within(f, 1e6)) {
            return Err("a fingertip force is not finite".into());
        }
        check_iso("the palm", &snap.palm)?;
        check_iso("the palm's target", &snap.palm_target)?;
        if !(snap.time.is_finite() && snap.time >= 0.0) {
            return Err("its time is not finite and >= 0".into());
        }
        if snap
            .error
            .as_ref()
            .is_some_and(|e| e.len() > bounds::ERROR_MESSAGE)
        {
            return Err("its error message is too long".into());
        }
        snap.extras.check_like(&me.extras, me.tip_force.len())?;
        check_tree(&snap.broad_phase, snap.colliders.len())
    }
}

/// The broad phase's tree, read back from its serialised form (rapier keeps it private):
/// it is the first field serialised.
fn tree_of(bp: &BroadPhaseBvh) -> Option<rapier3d::parry::partitioning::Bvh> {
    let bytes = postcard::to_stdvec(bp).ok()?;
    postcard::take_from_bytes(&bytes).ok().map(|(t, _)| t)
}

/// The broad phase's tree visits each node once, has at most a leaf per collider, each a
/// collider index, and bounded finite boxes: so no refit can recurse without end.
fn check_tree(bp: &BroadPhaseBvh, colliders: usize) -> Result<(), String> {
    use std::cell::{Cell, RefCell};
    use std::collections::HashSet;
    let bad = || Err("the broad phase's tree is malformed".to_string());
    let Some(t) = tree_of(bp) else {
        return bad();
    };
    if t.leaf_count() as usize > colliders {
        return bad();
    }
    let limit = bounds::BVH_NODES_PER_COLLIDER * (colliders + 2);
    let visited = Cell::new(0usize);
    let seen: RefCell<HashSet<*const u8>> = RefCell::new(HashSet::new());
    let broken = Cell::new(false);
    let check = |n: &rapier3d::parry::partitioning::BvhNode| {
        visited.set(visited.get() + 1);
        let ptr = n as *const _ as *const u8;
        let a = n.aabb();
        let finite = a.mins.is_finite()
            && a.maxs.is_finite()
            && a.mins.abs().max_element() <= 1e3
            && a.maxs.abs().max_element() <= 1e3;
        if visited.get() > limit || !seen.borrow_mut().insert(ptr) || !finite {
            broken.set(true);
            return false;
        }
        true
    };
    let mut leaves = HashSet::new();
    for leaf in t.leaves(check) {
        if leaf as usize >= colliders.max(1) * 2 + 64 || !leaves.insert(leaf) {
            return bad();
        }
        if leaves.len() > colliders + 1 {
            return bad();
        }
    }
    if broken.get() || leaves.len() as u32 != t.leaf_count() {
        return bad();
    }
    // With every node visited once and the count bounded, parry's own check cannot recurse
    // deeply; it checks the parents, the leaf counts and the leaves' index (not the boxes'
    // nesting, which a valid tree between refits need not have).
    let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if t.leaf_count() > 1 {
            t.assert_well_formed_topology_only()
        }
    }));
    if ok.is_err() {
        return bad();
    }
    Ok(())
}

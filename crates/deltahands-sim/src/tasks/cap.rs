//! Cap twisting (`DeltaHands/CapTwist-v0`).
//!
//! A palm-down hand over a bottle whose cap sits on a screw thread ([`crate::thread`])
//! must turn the cap open by `target_turns`, or with `remove` unscrew it until the thread
//! lets go and lift it 10 mm clear of the neck. The fingers start open around the cap.
//! The finger workspace allows a few tenths of a radian per grasp, so turning needs a
//! gait: grasp, twist, release, return, regrasp.

use deltahands_core::{Hand, Problem, Result};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
use crate::scenes::{cap_on_bottle, CapSpec, BOTTLE, CAP, OPEN_GAP, SQUEEZE};
use crate::tasks::config::Positive;
use crate::tasks::{
    check_fingers, check_positive, check_range, Cx, Drawable, ObsWriter, Part, Score, Task,
    TaskConfig, TaskEnv, TaskInfo, Term, Value, Wrist,
};
use crate::thread::{ThreadPhase, ThreadSpec};
use crate::world::World;

/// Reward coefficients (see the env docstring).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapReward {
    /// Per radian of opening progress in a step, the progress clipped to `clip`.
    pub rotation: f64,
    /// Largest progress counted in one step, rad.
    pub clip: f64,
    /// Per metre of lift progress after the thread lets go (`remove` only), clipped to
    /// `lift_clip` per step.
    pub lift: f64,
    pub lift_clip: f64,
    /// Per metre of mean fingertip-to-cap gap (surface to surface).
    pub proximity: f64,
    /// Times the actuator travel of the step (sum of |change| / stroke).
    pub energy: f64,
    /// Once, on success (which ends the episode).
    pub success: f64,
    /// When the free-standing bottle falls over.
    pub fall: f64,
}

impl Default for CapReward {
    fn default() -> Self {
        Self {
            rotation: 20.0,
            clip: 0.05,
            lift: 100.0,
            lift_clip: 0.002,
            proximity: 20.0,
            energy: 0.1,
            success: 10.0,
            fall: 10.0,
        }
    }
}

/// The cap task's own parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapParams {
    /// The wrist moves the palm too: x, y, z velocity (up to 0.1 m/s) and yaw rate (up to
    /// 1 rad/s), four more action values; the palm stays within 5 cm of home per axis.
    pub wrist: bool,
    /// Turns to open (0.5; the levels are 0.25, 0.5 and 1; at most `free_turns` unless
    /// `remove`).
    pub target_turns: Positive,
    /// Unscrew until the thread lets go, then lift the cap `remove_height` clear.
    pub remove: bool,
    /// The bottle stands free on the table instead of being fixed to it.
    pub free_bottle: bool,
    /// Cap and bottle geometry.
    pub cap: CapSpec,
    /// Thread pitch, m per turn (4 mm).
    pub pitch: f64,
    /// Turns until the thread lets go (1.5).
    pub free_turns: f64,
    /// Static friction torque range, N m (5 to 25 mN m, a loosened cap).
    pub static_torque: [f64; 2],
    /// Kinetic over static friction, range (0.6 to 0.9).
    pub kinetic_ratio: [f64; 2],
    /// Viscous torque per angular speed of the sliding cap, N m s/rad (5 mN m per rad/s).
    pub viscous: f64,
    /// Cap friction coefficient range (against the TPU tips the smaller one applies).
    pub friction: [f64; 2],
    /// Cap mass range, kg.
    pub mass: [f64; 2],
    /// Clearance of the cap's bottom above the neck that counts as removed, m.
    pub remove_height: f64,
    /// The free-standing bottle has fallen when its axis tilts more than this, rad.
    pub fall_tilt: f64,
    pub reward: CapReward,
}

impl Default for CapParams {
    fn default() -> Self {
        Self {
            wrist: false,
            target_turns: Positive::new(0.5).expect("positive"),
            remove: false,
            free_bottle: false,
            cap: CapSpec::default(),
            pitch: 0.004,
            free_turns: 1.5,
            static_torque: [0.005, 0.025],
            kinetic_ratio: [0.6, 0.9],
            viscous: 5e-3,
            friction: [0.6, 1.0],
            mass: [0.004, 0.008],
            remove_height: 0.010,
            fall_tilt: 0.5,
            reward: CapReward::default(),
        }
    }
}

/// The cap task's configuration.
pub type CapConfig = TaskConfig<CapParams>;
/// One cap world.
pub type CapEnv = TaskEnv<CapTask>;

/// Control steps the scripted gait needs per turn on the default cap, and for its first
/// grasp: a fit to the slowest of 100 seeded episodes at 0.25, 0.5 and 1 turn (paper-9;
/// 159, 298 and 550 steps; see docs/cap.md).
pub const SCRIPTED_STEPS_PER_TURN: f64 = 540.0;
pub const SCRIPTED_STEPS_FIRST_GRASP: f64 = 30.0;

impl CapParams {
    /// Turns the level needs: `target_turns`, or with `remove` the thread's turns.
    pub fn level_turns(&self) -> f64 {
        if self.remove {
            self.free_turns
        } else {
            self.target_turns.get()
        }
    }

    /// 1.5 times the scripted gait's need for the level (plus a lift for `remove`), env
    /// steps: the default time limit.
    pub fn scripted_time_limit(&self) -> usize {
        let lift = if self.remove { 60.0 } else { 0.0 };
        (1.5 * (SCRIPTED_STEPS_FIRST_GRASP + SCRIPTED_STEPS_PER_TURN * self.level_turns() + lift))
            .ceil() as usize
    }

    fn thread(&self) -> ThreadSpec {
        let mut t = ThreadSpec::new(CAP, BOTTLE, [0.0; 3], [0.0; 3]);
        t.pitch = self.pitch;
        t.free_turns = self.free_turns;
        t.viscous = self.viscous;
        t.static_torque = self.static_torque[1];
        t.kinetic_torque = self.static_torque[1] * self.kinetic_ratio[0];
        t
    }

    /// The cap scene's geometry with this config's free bottle.
    fn cap_spec(&self) -> CapSpec {
        CapSpec {
            free_bottle: self.free_bottle,
            ..self.cap
        }
    }
}

/// What one step reports besides observation, reward and `is_success`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CapInfo {
    /// The free-standing bottle fell over.
    pub bottle_fallen: bool,
    /// The thread has let go of the cap.
    pub cap_released: bool,
    /// Unwrapped opening angle, turns.
    pub turns: f64,
    /// Lift of the cap above its seat, m.
    pub lift: f64,
    /// Number of fingertips touching the cap (contact force above 0.05 N).
    pub contacts: f64,
}

impl TaskInfo for CapInfo {
    const FLAGS: &'static [&'static str] = &["bottle_fallen", "cap_released"];
    const VALUES: &'static [&'static str] = &["turns", "lift", "contacts"];
    fn flag(&self, k: usize) -> bool {
        [self.bottle_fallen, self.cap_released][k]
    }
    fn value(&self, k: usize) -> f64 {
        [self.turns, self.lift, self.contacts][k]
    }
}

/// The cap task's state.
#[derive(Serialize, Deserialize)]
pub struct CapTask {
    palm_home: Isometry3<f64>,
    cap_radius: f64,
    last_angle: f64,
    last_lift: f64,
}

/// Contact force (N) above which a fingertip counts as touching the cap.
const TOUCH: f64 = 0.05;

impl Task for CapTask {
    type Params = CapParams;
    type Info = CapInfo;
    const NAME: &'static str = "cap";
    const ID: &'static str = "DeltaHands/CapTwist-v0";

    fn check_state(&self, d: &Self) -> std::result::Result<(), String> {
        if !(d.cap_radius > 0.0 && d.cap_radius <= 0.1) {
            return Err("its cap radius is out of bounds".into());
        }
        Ok(())
    }

    fn check(cfg: &CapConfig, p: &mut Vec<Problem>) {
        let t = &cfg.task;
        check_range(p, "static_torque", t.static_torque, 0.0, 1.0);
        check_range(p, "kinetic_ratio", t.kinetic_ratio, 0.0, 1.0);
        check_range(p, "friction", t.friction, 0.0, 10.0);
        check_range(p, "mass", t.mass, 1e-4, 1.0);
        check_positive(p, "pitch", t.pitch);
        check_positive(p, "free_turns", t.free_turns);
        check_positive(p, "remove_height", t.remove_height);
        check_positive(p, "fall_tilt", t.fall_tilt);
        check_positive(p, "viscous", t.viscous);
        if !t.remove && t.target_turns.get() > t.free_turns {
            p.push(Problem::new(
                "target_turns",
                format!(
                    "must not exceed the thread's free_turns ({}) unless remove=True, got {}",
                    t.free_turns,
                    t.target_turns.get()
                ),
            ));
        }
        check_fingers(p, &cfg.hand, "cap", 2, "");
    }

    fn wrist(cfg: &CapConfig) -> Wrist {
        Wrist::optional(cfg.task.wrist)
    }

    fn default_time_limit(cfg: &CapConfig) -> usize {
        cfg.task.scripted_time_limit()
    }

    fn terms(cfg: &CapConfig) -> Vec<Term> {
        let mut v = vec![
            Term::public("target_turns", 1),
            Term::privileged("cap_angle", 3),
            Term::privileged("cap_angular_velocity", 1),
            Term::privileged("cap_lift", 1),
            Term::privileged("cap_position", 3),
        ];
        if cfg.task.free_bottle {
            v.push(Term::privileged("bottle_pose", 7));
        }
        v
    }

    fn build(cfg: &CapConfig) -> Result<(World, CapTask)> {
        let t = &cfg.task;
        let mut spec = t.cap_spec();
        spec.mass = 0.5 * (t.mass[0] + t.mass[1]);
        spec.friction = 0.5 * (t.friction[0] + t.friction[1]);
        let scene = cap_on_bottle(spec, t.thread());
        let mut world = World::new(cfg.hand.clone(), &scene, cfg.common.physics)?;
        let palm_home = palm_down_at(&cfg.hand, [0.0, 0.0], t.cap.cap_centre_z());
        world.place_palm(palm_home);
        Ok((
            world,
            CapTask {
                palm_home,
                cap_radius: t.cap.radius,
                last_angle: 0.0,
                last_lift: 0.0,
            },
        ))
    }

    fn reset(&mut self, cx: &mut Cx<CapParams>, rng: &mut Pcg64) {
        let cfg = cx.cfg.clone();
        let t = &cfg.task;
        let st = rng.random_range(t.static_torque[0]..=t.static_torque[1]);
        let ratio = rng.random_range(t.kinetic_ratio[0]..=t.kinetic_ratio[1]);
        cx.world.set_thread_friction(st, st * ratio);
        let friction = rng.random_range(t.friction[0]..=t.friction[1]);
        let mass = rng.random_range(t.mass[0]..=t.mass[1]);
        cx.world.set_object_material(CAP, mass, friction);
        // The hand is placed within 1 mm of the bottle's axis, yawed up to 0.1 rad.
        let jitter = Vector3::new(
            rng.random_range(-0.001..=0.001),
            rng.random_range(-0.001..=0.001),
            0.0,
        );
        let yaw = rng.random_range(-0.1..=0.1);
        let home = Isometry3::from_parts(
            Translation3::from(self.palm_home.translation.vector + jitter),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * self.palm_home.rotation,
        );
        cx.driver.place_palm(&mut cx.world, home);
        let r = cfg.hand.spec().tip.radius;
        let z = grasp_height(&cfg.hand);
        let open = actuators_for_tips(
            &cfg.hand,
            &ring(&cfg.hand, self.cap_radius + r + OPEN_GAP, z),
        );
        cx.world.place_actuators(&open);
        cx.world.steps(2);
        self.last_angle = angle(&cx.world);
        self.last_lift = cx.world.thread_lift();
    }

    fn score(&mut self, cx: &Cx<CapParams>) -> Score<CapInfo> {
        let t = &cx.cfg.task;
        let w = &cx.world;
        let mut out = Score::<CapInfo>::default();
        let thread = *w.thread().expect("the cap scene has a thread");
        let angle = thread.angle;
        let lift = w.thread_lift();
        let rw = t.reward;
        let progress = (angle - self.last_angle).clamp(-rw.clip, rw.clip);
        let mut r = rw.rotation * progress;
        if t.remove && thread.phase != ThreadPhase::Engaged {
            r += rw.lift * (lift - self.last_lift).clamp(-rw.lift_clip, rw.lift_clip);
        }
        self.last_angle = angle;
        self.last_lift = lift;
        r -= rw.proximity * self.mean_gap(cx);
        r -= rw.energy * cx.driver.travel(w);
        let n = cx.cfg.hand.num_fingers();
        out.info.turns = angle / std::f64::consts::TAU;
        out.info.lift = lift;
        out.info.cap_released = thread.phase != ThreadPhase::Engaged;
        out.info.contacts = (0..n)
            .filter(|&k| w.tip_force(k).norm() > TOUCH && self.gap(cx, k) < 0.001)
            .count() as f64;
        let clear = thread.spec.lift_at(thread.spec.release_angle()) + thread.spec.skirt;
        let success = if t.remove {
            thread.phase == ThreadPhase::Free && lift >= clear + t.remove_height
        } else {
            out.info.turns >= t.target_turns.get()
        };
        if success {
            r += rw.success;
            out.success = true;
            out.terminated = true;
        }
        if t.free_bottle {
            let up = w.object_pose(BOTTLE).rotation * Vector3::z();
            if up.z < t.fall_tilt.cos() {
                out.info.bottle_fallen = true;
                out.terminated = true;
                r -= rw.fall;
            }
        }
        out.reward = r;
        out
    }

    fn observe(&self, cx: &Cx<CapParams>, part: Part, w: &mut ObsWriter) {
        let world = &cx.world;
        match part {
            Part::Public => {
                w.term("target_turns");
                w.put(cx.cfg.task.level_turns());
            }
            Part::Privileged => {
                let t = world.thread().expect("thread");
                w.term("cap_angle");
                w.put(t.last_twist.cos());
                w.put(t.last_twist.sin());
                w.put(t.angle / std::f64::consts::TAU);
                w.term("cap_angular_velocity");
                w.put(t.speed);
                w.term("cap_lift");
                w.put(world.thread_lift());
                w.term("cap_position");
                w.put_all(world.object_pose(CAP).translation.vector.iter().copied());
                if cx.cfg.task.free_bottle {
                    w.term("bottle_pose");
                    let p = world.object_pose(BOTTLE);
                    w.put_all(p.translation.vector.iter().copied());
                    let q = p.rotation.quaternion();
                    w.put_all([q.w, q.i, q.j, q.k]);
                }
            }
        }
    }

    fn state(&self, cx: &Cx<CapParams>) -> Vec<(&'static str, Value)> {
        let w = &cx.world;
        let t = w.thread().expect("thread");
        vec![
            ("turns", Value::Float(t.angle / std::f64::consts::TAU)),
            ("lift", Value::Float(w.thread_lift())),
            ("cap_radius", Value::Float(cx.cfg.task.cap.radius)),
            (
                "phase",
                Value::Text(format!("{:?}", t.phase).to_lowercase()),
            ),
            ("static_torque", Value::Float(t.spec.static_torque)),
            (
                "palm",
                Value::Floats(w.palm_pose().translation.vector.as_slice().to_vec()),
            ),
        ]
    }

    fn draw(&self, cx: &Cx<CapParams>) -> Vec<Drawable> {
        let c = cx.cfg.task.cap;
        let w = &cx.world;
        let bp = w.object_pose(BOTTLE);
        let hb = 0.5 * c.bottle_height;
        let blue = [70, 130, 190];
        let cylinder = |pose, radius, half_height, colour| Drawable::Cylinder {
            pose,
            radius,
            half_height,
            colour,
            wire: false,
        };
        vec![
            cylinder(bp, c.bottle_radius, hb, blue),
            cylinder(
                bp * Translation3::new(0.0, 0.0, hb + 0.5 * c.neck_height),
                c.neck_radius,
                0.5 * c.neck_height,
                blue,
            ),
            cylinder(w.object_pose(CAP), c.radius, 0.5 * c.height, [200, 60, 50]),
        ]
    }

    /// The hand pinching the cap on its thread (the cap task's grasp).
    fn ceiling_world(hand: &Hand) -> Result<World> {
        let cap = CapSpec::default();
        let scene = cap_on_bottle(cap, ThreadSpec::new(0, 1, [0.0; 3], [0.0; 3]));
        let mut w = World::new(hand.clone(), &scene, Default::default())?;
        w.place_palm(palm_down_at(hand, [0.0, 0.0], cap.cap_centre_z()));
        let r = hand.spec().tip.radius;
        let z = grasp_height(hand);
        let pinch = actuators_for_tips(hand, &ring(hand, cap.radius + r - SQUEEZE, z));
        w.set_actuator_targets(&pinch);
        w.steps((0.8 / w.params().schedule.dt) as usize);
        Ok(w)
    }
}

/// Unwrapped opening angle of the cap, rad.
fn angle(w: &World) -> f64 {
    w.thread().map_or(0.0, |t| t.angle)
}

impl CapTask {
    /// Gap between fingertip k's surface and the cap's surface, m (0 when touching).
    fn gap(&self, cx: &Cx<CapParams>, k: usize) -> f64 {
        let w = &cx.world;
        let cap = w.object_pose(CAP);
        let p = cap.inverse_transform_point(&Point3::from(w.tip_position(k)));
        let h = 0.5 * cx.cfg.task.cap.height;
        let radial = (p.coords.xy().norm() - self.cap_radius).max(0.0);
        let axial = (p.z.abs() - h).max(0.0);
        ((radial * radial + axial * axial).sqrt() - cx.cfg.hand.spec().tip.radius).max(0.0)
    }

    fn mean_gap(&self, cx: &Cx<CapParams>) -> f64 {
        let n = cx.cfg.hand.num_fingers();
        (0..n).map(|k| self.gap(cx, k)).sum::<f64>() / n as f64
    }
}

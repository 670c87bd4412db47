//! Cap twisting (`DeltaHands/CapTwist-v0`).
//!
//! A palm-down hand over a bottle whose cap sits on a screw thread ([`crate::thread`])
//! must turn the cap open by `target_turns`, or with `remove` unscrew it until the thread
//! lets go and lift it 10 mm clear of the neck. The fingers start open around the cap.
//! The finger workspace allows a few tenths of a radian per grasp, so turning needs a
//! gait: grasp, twist, release, return, regrasp.

use deltahands_core::{Error, Hand, Problem, Result};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::control::{ActionMode, Control};
use crate::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
use crate::scenes::{cap_on_bottle, CapSpec, BOTTLE, CAP, OPEN_GAP};
use crate::tasks::driver::{scrub, Driver};
use crate::tasks::{check_positive, check_range, StepOut, Task, TaskInfo};
use crate::thread::{ThreadPhase, ThreadSpec};
use crate::world::{PhysicsParams, Snapshot, World};

/// Reward coefficients (see the env docstring).
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// Times the squared norm of the action.
    pub action: f64,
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
            action: 0.01,
            energy: 0.1,
            success: 10.0,
            fall: 10.0,
        }
    }
}

/// The task's configuration; every field has a documented default.
#[derive(Debug, Clone)]
pub struct CapConfig {
    pub hand: Hand,
    pub control: Control,
    pub action_mode: ActionMode,
    pub wrist: bool,
    /// Include the privileged observation terms.
    pub privileged: bool,
    /// Control period, s (20 Hz).
    pub control_dt: f64,
    /// Time limit in control steps; `None` picks about 1.5 times what the scripted gait
    /// needs for the level (see [`CapConfig::time_limit`]).
    pub max_episode_steps: Option<usize>,
    pub physics: PhysicsParams,
    /// Cap and bottle geometry; `cap.free_bottle` lets the bottle stand free.
    pub cap: CapSpec,
    /// Thread pitch, m per turn (4 mm), and turns until it lets go (1.5).
    pub pitch: f64,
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
    /// Turns to open (0.5; the levels are 0.25, 0.5 and 1).
    pub target_turns: f64,
    /// Unscrew until the thread lets go, then lift the cap `remove_height` clear.
    pub remove: bool,
    /// Clearance of the cap's bottom above the neck that counts as removed, m.
    pub remove_height: f64,
    /// The free-standing bottle has fallen when its axis tilts more than this, rad.
    pub fall_tilt: f64,
    pub reward: CapReward,
}

/// Control steps the scripted gait needs per turn on the default cap, and for its first
/// grasp: a fit to the slowest of 100 seeded episodes at 0.25, 0.5 and 1 turn (paper-9;
/// 159, 298 and 550 steps; see the README).
pub const SCRIPTED_STEPS_PER_TURN: f64 = 540.0;
pub const SCRIPTED_STEPS_FIRST_GRASP: f64 = 30.0;

impl CapConfig {
    pub fn new(hand: Hand) -> CapConfig {
        CapConfig {
            hand,
            control: Control::Actuators,
            action_mode: ActionMode::Absolute,
            wrist: false,
            privileged: true,
            control_dt: 0.05,
            max_episode_steps: None,
            physics: PhysicsParams::default(),
            cap: CapSpec::default(),
            pitch: 0.004,
            free_turns: 1.5,
            static_torque: [0.005, 0.025],
            kinetic_ratio: [0.6, 0.9],
            viscous: 5e-3,
            friction: [0.6, 1.0],
            mass: [0.004, 0.008],
            target_turns: 0.5,
            remove: false,
            remove_height: 0.010,
            fall_tilt: 0.5,
            reward: CapReward::default(),
        }
    }

    pub fn physics_steps(&self) -> usize {
        (self.control_dt / self.physics.schedule.dt)
            .round()
            .max(1.0) as usize
    }

    /// Turns the level needs: `target_turns`, or with `remove` the thread's turns.
    pub fn level_turns(&self) -> f64 {
        if self.remove {
            self.free_turns
        } else {
            self.target_turns
        }
    }

    /// The time limit in control steps: `max_episode_steps`, or 1.5 times the scripted
    /// gait's need for the level (plus a lift for `remove`).
    pub fn time_limit(&self) -> usize {
        self.max_episode_steps.unwrap_or_else(|| {
            let lift = if self.remove { 60.0 } else { 0.0 };
            (1.5 * (SCRIPTED_STEPS_FIRST_GRASP
                + SCRIPTED_STEPS_PER_TURN * self.level_turns()
                + lift))
                .ceil() as usize
        })
    }

    fn check(&self) -> Result<()> {
        let mut p = Vec::new();
        check_range(&mut p, "static_torque", self.static_torque, 0.0, 1.0);
        check_range(&mut p, "kinetic_ratio", self.kinetic_ratio, 0.0, 1.0);
        check_range(&mut p, "friction", self.friction, 0.0, 10.0);
        check_range(&mut p, "mass", self.mass, 1e-4, 1.0);
        check_positive(&mut p, "pitch", self.pitch);
        check_positive(&mut p, "free_turns", self.free_turns);
        check_positive(&mut p, "target_turns", self.target_turns);
        check_positive(&mut p, "remove_height", self.remove_height);
        check_positive(&mut p, "fall_tilt", self.fall_tilt);
        check_positive(&mut p, "viscous", self.viscous);
        if !self.remove && self.target_turns > self.free_turns {
            p.push(Problem::new(
                "target_turns",
                format!(
                    "must not exceed the thread's free_turns ({}) unless remove=True, got {}",
                    self.free_turns, self.target_turns
                ),
            ));
        }
        if self.max_episode_steps == Some(0) {
            p.push(Problem::new("max_episode_steps", "must be >= 1"));
        }
        if self.control_dt.is_nan() || self.control_dt < self.physics.schedule.dt {
            p.push(Problem::new(
                "control_dt",
                "must be at least the physics step",
            ));
        }
        if self.hand.num_fingers() < 2 {
            p.push(Problem::new(
                "hand",
                "the cap task needs at least 2 fingers",
            ));
        }
        if p.is_empty() {
            Ok(())
        } else {
            Err(Error::Config(p))
        }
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
}

/// Named slices of the observation vector, in order: (name, size, privileged).
pub fn observation_layout(cfg: &CapConfig) -> Vec<(&'static str, usize, bool)> {
    let mut v = Driver::hand_layout(&cfg.hand, cfg.wrist);
    v.push(("target_turns", 1, false));
    if cfg.privileged {
        v.extend(Driver::tips_layout(&cfg.hand));
        v.extend([
            ("cap_angle", 3, true),
            ("cap_angular_velocity", 1, true),
            ("cap_lift", 1, true),
            ("cap_position", 3, true),
        ]);
        if cfg.cap.free_bottle {
            v.push(("bottle_pose", 7, true));
        }
    }
    v
}

/// What one step reports besides observation and reward.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CapInfo {
    pub is_success: bool,
    pub physics_error: bool,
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
    const FLAGS: &'static [&'static str] = &[
        "is_success",
        "physics_error",
        "bottle_fallen",
        "cap_released",
    ];
    const VALUES: &'static [&'static str] = &["turns", "lift", "contacts"];
    fn flag(&self, k: usize) -> bool {
        [
            self.is_success,
            self.physics_error,
            self.bottle_fallen,
            self.cap_released,
        ][k]
    }
    fn value(&self, k: usize) -> f64 {
        [self.turns, self.lift, self.contacts][k]
    }
    fn set_physics_error(&mut self) {
        self.physics_error = true;
    }
}

/// One cap world with its task state.
pub struct CapEnv {
    cfg: std::sync::Arc<CapConfig>,
    driver: Driver,
    world: World,
    base: Snapshot,
    rng: Pcg64,
    palm_home: Isometry3<f64>,
    cap_radius: f64,
    last_angle: f64,
    last_lift: f64,
    steps: usize,
    obs_dim: usize,
}

/// Contact force (N) above which a fingertip counts as touching the cap.
const TOUCH: f64 = 0.05;

impl Task for CapEnv {
    type Config = CapConfig;
    type Info = CapInfo;

    fn new(cfg: std::sync::Arc<CapConfig>) -> Result<CapEnv> {
        cfg.check()?;
        let driver = Driver::new(&cfg.hand, cfg.control.clone(), cfg.action_mode, cfg.wrist)?;
        let mut spec = cfg.cap;
        spec.mass = 0.5 * (cfg.mass[0] + cfg.mass[1]);
        spec.friction = 0.5 * (cfg.friction[0] + cfg.friction[1]);
        let scene = cap_on_bottle(spec, cfg.thread());
        let mut world = World::new(cfg.hand.clone(), &scene, cfg.physics)?;
        let palm_home = palm_down_at(&cfg.hand, [0.0, 0.0], cfg.cap.cap_centre_z());
        world.place_palm(palm_home);
        let base = world.snapshot();
        let obs_dim = observation_layout(&cfg).iter().map(|t| t.1).sum();
        Ok(CapEnv {
            driver,
            world,
            base,
            rng: Pcg64::seed_from_u64(0),
            palm_home,
            cap_radius: cfg.cap.radius,
            last_angle: 0.0,
            last_lift: 0.0,
            steps: 0,
            obs_dim,
            cfg,
        })
    }

    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn action_dim(&self) -> usize {
        self.driver.dim()
    }
    fn world(&self) -> &World {
        &self.world
    }
    fn seed(&mut self, seed: u64) {
        self.rng = Pcg64::seed_from_u64(seed);
    }
    fn inject_fault(&mut self) {
        self.driver.inject_fault();
    }

    fn reset(&mut self, obs: &mut [f32]) {
        let cfg = self.cfg.clone();
        self.world.restore(&self.base);
        let st = self
            .rng
            .random_range(cfg.static_torque[0]..=cfg.static_torque[1]);
        let ratio = self
            .rng
            .random_range(cfg.kinetic_ratio[0]..=cfg.kinetic_ratio[1]);
        self.world.set_thread_friction(st, st * ratio);
        let friction = self.rng.random_range(cfg.friction[0]..=cfg.friction[1]);
        let mass = self.rng.random_range(cfg.mass[0]..=cfg.mass[1]);
        self.world.set_object_material(CAP, mass, friction);
        // The hand is placed within 1 mm of the bottle's axis, yawed up to 0.1 rad.
        let jitter = Vector3::new(
            self.rng.random_range(-0.001..=0.001),
            self.rng.random_range(-0.001..=0.001),
            0.0,
        );
        let yaw = self.rng.random_range(-0.1..=0.1);
        let home = Isometry3::from_parts(
            Translation3::from(self.palm_home.translation.vector + jitter),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * self.palm_home.rotation,
        );
        self.driver.place_palm(&mut self.world, home);
        let r = cfg.hand.spec().tip.radius;
        let z = grasp_height(&cfg.hand);
        let open = actuators_for_tips(
            &cfg.hand,
            &ring(&cfg.hand, self.cap_radius + r + OPEN_GAP, z),
        );
        self.world.place_actuators(&open);
        self.world.steps(2);
        self.driver.start(&self.world);
        self.last_angle = self.angle();
        self.last_lift = self.world.thread_lift();
        self.steps = 0;
        self.write_obs(obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut<CapInfo> {
        let cfg = self.cfg.clone();
        let failed = self
            .driver
            .step(&mut self.world, action, cfg.control_dt, cfg.physics_steps());
        self.steps += 1;
        let mut out = StepOut::<CapInfo>::default();
        if failed {
            out.truncated = true;
            out.info.physics_error = true;
            self.write_obs(obs);
            scrub(obs);
            return out;
        }
        let thread = *self.world.thread().expect("the cap scene has a thread");
        let angle = thread.angle;
        let lift = self.world.thread_lift();
        let rw = cfg.reward;
        let progress = (angle - self.last_angle).clamp(-rw.clip, rw.clip);
        let mut r = rw.rotation * progress;
        if cfg.remove && thread.phase != ThreadPhase::Engaged {
            r += rw.lift * (lift - self.last_lift).clamp(-rw.lift_clip, rw.lift_clip);
        }
        self.last_angle = angle;
        self.last_lift = lift;
        r -= rw.proximity * self.mean_gap();
        let a2: f64 = action.iter().map(|a| (*a as f64).powi(2)).sum();
        r -= rw.action * a2 + rw.energy * self.driver.travel(&self.world);
        let n = cfg.hand.num_fingers();
        out.info.turns = angle / std::f64::consts::TAU;
        out.info.lift = lift;
        out.info.cap_released = thread.phase != ThreadPhase::Engaged;
        out.info.contacts = (0..n)
            .filter(|&k| self.world.tip_force(k).norm() > TOUCH && self.touches_cap(k))
            .count() as f64;
        let clear = thread.spec.lift_at(thread.spec.release_angle()) + thread.spec.skirt;
        let success = if cfg.remove {
            thread.phase == ThreadPhase::Free && lift >= clear + cfg.remove_height
        } else {
            out.info.turns >= cfg.target_turns
        };
        if success {
            r += rw.success;
            out.info.is_success = true;
            out.terminated = true;
        }
        if cfg.cap.free_bottle {
            let up = self.world.object_pose(BOTTLE).rotation * Vector3::z();
            if up.z < cfg.fall_tilt.cos() {
                out.info.bottle_fallen = true;
                out.terminated = true;
                r -= rw.fall;
            }
        }
        if !out.terminated && self.steps >= cfg.time_limit() {
            out.truncated = true;
        }
        out.reward = r;
        self.write_obs(obs);
        out
    }
}

impl CapEnv {
    pub fn config(&self) -> &CapConfig {
        &self.cfg
    }

    /// Unwrapped opening angle of the cap, rad.
    pub fn angle(&self) -> f64 {
        self.world.thread().map_or(0.0, |t| t.angle)
    }

    /// Gap between fingertip k's surface and the cap's surface, m (0 when touching).
    fn gap(&self, k: usize) -> f64 {
        let cap = self.world.object_pose(CAP);
        let p = cap.inverse_transform_point(&Point3::from(self.world.tip_position(k)));
        let h = 0.5 * self.cfg.cap.height;
        let radial = (p.coords.xy().norm() - self.cap_radius).max(0.0);
        let axial = (p.z.abs() - h).max(0.0);
        ((radial * radial + axial * axial).sqrt() - self.cfg.hand.spec().tip.radius).max(0.0)
    }

    fn touches_cap(&self, k: usize) -> bool {
        self.gap(k) < 0.001
    }

    fn mean_gap(&self) -> f64 {
        let n = self.cfg.hand.num_fingers();
        (0..n).map(|k| self.gap(k)).sum::<f64>() / n as f64
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let w = &self.world;
        let mut i = 0;
        let mut put = |v: f64| {
            obs[i] = v as f32;
            i += 1;
        };
        self.driver.write_hand(w, &mut put);
        put(self.cfg.level_turns());
        if self.cfg.privileged {
            Driver::write_tips(w, &mut put);
            let t = w.thread().expect("thread");
            put(t.last_twist.cos());
            put(t.last_twist.sin());
            put(t.angle / std::f64::consts::TAU);
            put(t.speed);
            put(w.thread_lift());
            for v in w.object_pose(CAP).translation.vector.iter() {
                put(*v);
            }
            if self.cfg.cap.free_bottle {
                let p = w.object_pose(BOTTLE);
                for v in p.translation.vector.iter() {
                    put(*v);
                }
                let q = p.rotation.quaternion();
                for v in [q.w, q.i, q.j, q.k] {
                    put(v);
                }
            }
        }
        debug_assert_eq!(i, self.obs_dim);
    }
}

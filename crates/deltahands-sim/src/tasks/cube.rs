//! In-hand cube repositioning (`DeltaHands/CubeReposition-v0`).
//!
//! A cube held by the fingers at the start of each episode is to be moved to a goal
//! position and yaw. Goals are drawn the same way for every hand.

use deltahands_core::{Error, Hand, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::control::{ActionMode, Control};
use crate::grasp::{actuators_for_tips, grasp_height, ring};
use crate::scenes::{cube_on_table, CubeSpec, SQUEEZE};
use crate::tasks::driver::{scrub, yaw_of, Driver};
use crate::tasks::{StepOut, Task, TaskInfo};
use crate::world::{rpy_rotation, PhysicsParams, Snapshot, World};

/// Where an episode starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// The cube held by the fingers 20 mm above the table (default).
    Hand,
    /// The cube on the table between the open fingers.
    Table,
}

/// Reward coefficients (see the env docstring).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reward {
    /// Weight of the position term `1 / (1 + d / 0.01 m)`.
    pub position: f64,
    /// Weight of the yaw term `1 / (1 + e / 0.1 rad)`.
    pub yaw: f64,
    /// Each step within the success thresholds.
    pub within: f64,
    /// Once, when the thresholds have been held for `hold_steps`.
    pub success: f64,
    /// On a drop.
    pub drop: f64,
    /// Times the squared norm of the action.
    pub action: f64,
}

impl Default for Reward {
    fn default() -> Self {
        Self {
            position: 1.0,
            yaw: 1.0,
            within: 1.0,
            success: 10.0,
            drop: 10.0,
            action: 0.01,
        }
    }
}

/// The task's configuration; every field has a documented default.
#[derive(Debug, Clone)]
pub struct CubeConfig {
    pub hand: Hand,
    pub control: Control,
    pub action_mode: ActionMode,
    pub wrist: bool,
    /// Include the privileged observation terms.
    pub privileged: bool,
    pub start: Start,
    /// Control period, s (20 Hz).
    pub control_dt: f64,
    /// Time limit in control steps (5 s).
    pub max_episode_steps: usize,
    pub physics: PhysicsParams,
    /// Cube edge range, m.
    pub size: [f64; 2],
    /// Cube mass range, kg.
    pub mass: [f64; 2],
    /// Cube friction range.
    pub friction: [f64; 2],
    /// Goal offset: disc radius (m), height half-range (m), yaw half-range (rad).
    pub goal_radius: f64,
    pub goal_height: f64,
    pub goal_yaw: f64,
    /// A goal is at least this far from the start: position (m) or yaw (rad).
    pub goal_min_position: f64,
    pub goal_min_yaw: f64,
    /// Success thresholds: position (m), yaw (rad), held for this many steps.
    pub success_position: f64,
    pub success_yaw: f64,
    pub hold_steps: usize,
    pub reward: Reward,
}

/// Height of the held cube's centre above its resting height, m.
pub const LIFT: f64 = 0.02;

impl CubeConfig {
    pub fn new(hand: Hand) -> CubeConfig {
        CubeConfig {
            hand,
            control: Control::Actuators,
            action_mode: ActionMode::Absolute,
            wrist: false,
            privileged: true,
            start: Start::Hand,
            control_dt: 0.05,
            max_episode_steps: 100,
            physics: PhysicsParams::default(),
            size: [0.028, 0.032],
            mass: [0.020, 0.040],
            friction: [0.4, 0.8],
            goal_radius: 0.008,
            goal_height: 0.004,
            goal_yaw: 0.4,
            goal_min_position: 0.006,
            goal_min_yaw: 0.15,
            success_position: 0.005,
            success_yaw: 0.1,
            hold_steps: 5,
            reward: Reward::default(),
        }
    }

    pub fn physics_steps(&self) -> usize {
        (self.control_dt / self.physics.schedule.dt)
            .round()
            .max(1.0) as usize
    }

    fn check(&self) -> Result<()> {
        let mut p = Vec::new();
        let range = |p: &mut Vec<deltahands_core::Problem>, name: &str, r: [f64; 2], lo: f64| {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] > lo && r[0] <= r[1]) {
                p.push(deltahands_core::Problem::new(
                    name,
                    format!("need finite {lo} < low <= high, got {r:?}"),
                ));
            }
        };
        range(&mut p, "size", self.size, 0.0);
        range(&mut p, "mass", self.mass, 0.0);
        range(&mut p, "friction", self.friction, -1e-12);
        if self.max_episode_steps == 0 {
            p.push(deltahands_core::Problem::new(
                "max_episode_steps",
                "must be >= 1",
            ));
        }
        if self.control_dt.is_nan() || self.control_dt < self.physics.schedule.dt {
            p.push(deltahands_core::Problem::new(
                "control_dt",
                "must be at least the physics step",
            ));
        }
        if self.hand.num_fingers() < 2 {
            p.push(deltahands_core::Problem::new(
                "hand",
                "the cube task needs at least 2 fingers",
            ));
        }
        if p.is_empty() {
            Ok(())
        } else {
            Err(Error::Config(p))
        }
    }
}

/// Named slices of the observation vector, in order: (name, size, privileged).
pub fn observation_layout(cfg: &CubeConfig) -> Vec<(&'static str, usize, bool)> {
    let mut v = Driver::hand_layout(&cfg.hand, cfg.wrist);
    v.push(("goal", 5, false));
    if cfg.privileged {
        v.extend(Driver::tips_layout(&cfg.hand));
        v.extend([
            ("cube_pose", 7, true),
            ("cube_velocity", 6, true),
            ("goal_error", 4, true),
        ]);
    }
    v
}

/// What one step reports besides observation and reward.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    pub is_success: bool,
    pub physics_error: bool,
    pub dropped: bool,
    /// Position error to the goal, m.
    pub goal_distance: f64,
    /// Yaw error to the goal, rad (modulo the cube's quarter-turn symmetry).
    pub yaw_error: f64,
}

impl TaskInfo for StepInfo {
    const FLAGS: &'static [&'static str] = &["is_success", "physics_error", "dropped"];
    const VALUES: &'static [&'static str] = &["goal_distance", "yaw_error"];
    fn flag(&self, k: usize) -> bool {
        [self.is_success, self.physics_error, self.dropped][k]
    }
    fn value(&self, k: usize) -> f64 {
        [self.goal_distance, self.yaw_error][k]
    }
    fn set_physics_error(&mut self) {
        self.physics_error = true;
    }
}

/// One cube world with its task state. The batch env is a vector of these.
pub struct CubeEnv {
    cfg: std::sync::Arc<CubeConfig>,
    driver: Driver,
    world: World,
    base: Snapshot,
    rng: Pcg64,
    goal_pos: Vector3<f64>,
    goal_yaw: f64,
    start_pos: Vector3<f64>,
    cube_half: f64,
    steps: usize,
    held: usize,
    palm_home: Isometry3<f64>,
    obs_dim: usize,
}

/// Wrap an angle to the cube's quarter-turn symmetry, in [-pi/4, pi/4).
fn wrap_quarter(a: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    (a + 0.5 * q).rem_euclid(q) - 0.5 * q
}

impl Task for CubeEnv {
    type Config = CubeConfig;
    type Info = StepInfo;

    fn new(cfg: std::sync::Arc<CubeConfig>) -> Result<CubeEnv> {
        cfg.check()?;
        let driver = Driver::new(&cfg.hand, cfg.control.clone(), cfg.action_mode, cfg.wrist)?;
        let half = 0.25 * (cfg.size[0] + cfg.size[1]);
        let scene = cube_on_table(CubeSpec {
            size: 2.0 * half,
            mass: 0.5 * (cfg.mass[0] + cfg.mass[1]),
            friction: 0.5 * (cfg.friction[0] + cfg.friction[1]),
        });
        let mut world = World::new(cfg.hand.clone(), &scene, cfg.physics)?;
        let lift = if cfg.start == Start::Hand { LIFT } else { 0.0 };
        let palm_home = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, half + lift + grasp_height(&cfg.hand)),
            rpy_rotation([std::f64::consts::PI, 0.0, 0.0]),
        );
        world.place_palm(palm_home);
        let base = world.snapshot();
        let obs_dim = observation_layout(&cfg).iter().map(|t| t.1).sum();
        Ok(CubeEnv {
            driver,
            world,
            base,
            rng: Pcg64::seed_from_u64(0),
            goal_pos: Vector3::zeros(),
            goal_yaw: 0.0,
            start_pos: Vector3::zeros(),
            cube_half: half,
            steps: 0,
            held: 0,
            palm_home,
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
        self.reset_episode(obs)
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut<StepInfo> {
        self.step_episode(action, obs)
    }
}

impl CubeEnv {
    pub fn config(&self) -> &CubeConfig {
        &self.cfg
    }
    pub fn goal(&self) -> (Vector3<f64>, f64) {
        (self.goal_pos, self.goal_yaw)
    }
    pub fn cube_half(&self) -> f64 {
        self.cube_half
    }

    fn tip_targets_world(&self, rho: f64) -> Vec<Vector3<f64>> {
        let z = grasp_height(&self.cfg.hand);
        ring(&self.cfg.hand, rho, z)
            .iter()
            .map(|t| (self.palm_home * nalgebra::Point3::from(*t)).coords)
            .collect()
    }

    fn reset_episode(&mut self, obs: &mut [f32]) {
        let cfg = self.cfg.clone();
        self.world.restore(&self.base);
        let size = self.rng.random_range(cfg.size[0]..=cfg.size[1]);
        let mass = self.rng.random_range(cfg.mass[0]..=cfg.mass[1]);
        let friction = self.rng.random_range(cfg.friction[0]..=cfg.friction[1]);
        let half = 0.5 * size;
        self.cube_half = half;
        self.world
            .set_object_box(0, Vector3::repeat(half), mass, friction);
        let jitter_xy = Vector3::new(
            self.rng.random_range(-0.001..=0.001),
            self.rng.random_range(-0.001..=0.001),
            0.0,
        );
        let yaw = std::f64::consts::FRAC_PI_4 + self.rng.random_range(-0.05..=0.05);
        let r = cfg.hand.spec().tip.radius;
        let z = grasp_height(&cfg.hand);
        let palm_z = self.palm_home.translation.z;
        let centre_z = palm_z - z;
        let cube = Isometry3::from_parts(
            Translation3::from(Vector3::new(0.0, 0.0, centre_z) + jitter_xy),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        self.driver.place_palm(&mut self.world, self.palm_home);
        match cfg.start {
            Start::Hand => {
                self.world.place_object(0, cube);
                let touch = self.tip_targets_world(half + r);
                let pinch = actuators_for_tips(&cfg.hand, &ring(&cfg.hand, half + r - SQUEEZE, z));
                self.world.place_grasp(&pinch, &touch);
            }
            Start::Table => {
                let on_table = Isometry3::from_parts(
                    Translation3::new(jitter_xy.x, jitter_xy.y, half),
                    cube.rotation,
                );
                self.world.place_object(0, on_table);
                let open = actuators_for_tips(
                    &cfg.hand,
                    &ring(&cfg.hand, half + r + crate::scenes::OPEN_GAP, z),
                );
                self.world.place_actuators(&open);
            }
        }
        // Two physics steps let the loaded grasp settle before the episode starts.
        self.world.steps(2);
        let start = self.world.object_pose(0);
        self.start_pos = start.translation.vector;
        let start_yaw = yaw_of(&start.rotation);
        loop {
            let a = self.rng.random_range(0.0..std::f64::consts::TAU);
            let rr = cfg.goal_radius * self.rng.random_range(0.0f64..=1.0).sqrt();
            let dz = self.rng.random_range(-cfg.goal_height..=cfg.goal_height);
            let dyaw = self.rng.random_range(-cfg.goal_yaw..=cfg.goal_yaw);
            let d = Vector3::new(rr * a.cos(), rr * a.sin(), dz);
            if d.norm() >= cfg.goal_min_position || dyaw.abs() >= cfg.goal_min_yaw {
                self.goal_pos = self.start_pos + d;
                self.goal_yaw = start_yaw + dyaw;
                break;
            }
        }
        self.driver.start(&self.world);
        self.steps = 0;
        self.held = 0;
        self.write_obs(obs);
    }

    fn errors(&self) -> (Vector3<f64>, f64) {
        let p = self.world.object_pose(0);
        let e = self.goal_pos - p.translation.vector;
        let yaw = wrap_quarter(self.goal_yaw - yaw_of(&p.rotation));
        (e, yaw)
    }

    fn step_episode(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut<StepInfo> {
        let cfg = self.cfg.clone();
        let failed = self
            .driver
            .step(&mut self.world, action, cfg.control_dt, cfg.physics_steps());
        self.steps += 1;
        let mut out = StepOut::<StepInfo>::default();
        if failed {
            out.truncated = true;
            out.info.physics_error = true;
            self.write_obs(obs);
            scrub(obs);
            return out;
        }
        let (e, yaw) = self.errors();
        let d = e.norm();
        out.info.goal_distance = d;
        out.info.yaw_error = yaw.abs();
        let within = d < cfg.success_position && yaw.abs() < cfg.success_yaw;
        self.held = if within { self.held + 1 } else { 0 };
        let p = self.world.object_pose(0).translation.vector;
        let dropped =
            p.z < self.start_pos.z - 0.015 || (p.xy() - self.start_pos.xy()).norm() > 0.03;
        let rw = cfg.reward;
        let a2: f64 = action.iter().map(|a| (*a as f64).powi(2)).sum();
        // Positive shaping (in the style of IsaacGymEnvs' 1 / (d_rot + 0.1)): each error
        // term gives up to 1 per step, so ending an episode early by dropping the cube
        // never pays, and since success does not end the episode, staying at the goal does.
        let mut r =
            rw.position / (1.0 + d / 0.01) + rw.yaw / (1.0 + yaw.abs() / 0.1) - rw.action * a2;
        if within {
            r += rw.within;
        }
        // Success does not end the episode: the policy is rewarded for holding the cube at
        // the goal until the time limit, and `is_success` reports whether it is held there.
        if self.held >= cfg.hold_steps {
            if self.held == cfg.hold_steps {
                r += rw.success;
            }
            out.info.is_success = true;
        }
        if dropped {
            r -= rw.drop;
            out.info.dropped = true;
            out.terminated = true;
        }
        if !out.terminated && self.steps >= cfg.max_episode_steps {
            out.truncated = true;
        }
        out.reward = r;
        self.write_obs(obs);
        out
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let w = &self.world;
        let mut i = 0;
        let mut put = |v: f64| {
            obs[i] = v as f32;
            i += 1;
        };
        self.driver.write_hand(w, &mut put);
        for v in self.goal_pos.iter() {
            put(*v);
        }
        put(self.goal_yaw.cos());
        put(self.goal_yaw.sin());
        if self.cfg.privileged {
            Driver::write_tips(w, &mut put);
            let p = w.object_pose(0);
            for v in p.translation.vector.iter() {
                put(*v);
            }
            let q = p.rotation.quaternion();
            for v in [q.w, q.i, q.j, q.k] {
                put(v);
            }
            let (lv, av) = w.object_velocity(0);
            for v in lv.iter().chain(av.iter()) {
                put(*v);
            }
            let (e, yaw) = self.errors();
            for v in e.iter() {
                put(*v);
            }
            put(yaw);
        }
        debug_assert_eq!(i, self.obs_dim);
    }
}

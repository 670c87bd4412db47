//! In-hand cube repositioning (`DeltaHands/CubeReposition-v0`).
//!
//! A cube held by the fingers at the start of each episode is to be moved to a goal
//! position and yaw. Goals are drawn the same way for every hand.

use deltahands_core::{Error, Hand, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::control::{ActionMap, ActionMode, Control, DELTA_SCALE, WRIST_SPEED, WRIST_YAW_RATE};
use crate::grasp::{actuators_for_tips, grasp_height, ring};
use crate::scenes::{cube_on_table, CubeSpec, SQUEEZE};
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
    let m = cfg.hand.num_actuators();
    let n = cfg.hand.num_fingers();
    let mut v = vec![
        ("actuator_positions", m, false),
        ("actuator_targets", m, false),
    ];
    if cfg.wrist {
        v.push(("palm_pose", 5, false));
    }
    v.push(("goal", 5, false));
    if cfg.privileged {
        v.extend([
            ("fingertip_positions", 3 * n, true),
            ("fingertip_forces", 3 * n, true),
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

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOut {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
}

/// One cube world with its task state. The batch env is a vector of these.
pub struct CubeEnv {
    cfg: std::sync::Arc<CubeConfig>,
    map: ActionMap,
    world: World,
    base: Snapshot,
    rng: Pcg64,
    target: Vec<f64>,
    act_buf: Vec<f64>,
    goal_pos: Vector3<f64>,
    goal_yaw: f64,
    start_pos: Vector3<f64>,
    cube_half: f64,
    steps: usize,
    held: usize,
    palm_home: Isometry3<f64>,
    wrist_pose: Isometry3<f64>,
    obs_dim: usize,
    fault_next_step: bool,
}

fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let x = q * Vector3::x();
    x.y.atan2(x.x)
}

/// Wrap an angle to the cube's quarter-turn symmetry, in [-pi/4, pi/4).
fn wrap_quarter(a: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    (a + 0.5 * q).rem_euclid(q) - 0.5 * q
}

impl CubeEnv {
    pub fn new(cfg: std::sync::Arc<CubeConfig>) -> Result<CubeEnv> {
        cfg.check()?;
        let map = ActionMap::new(&cfg.hand, cfg.control.clone(), cfg.action_mode, cfg.wrist)?;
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
        let m = cfg.hand.num_actuators();
        Ok(CubeEnv {
            map,
            world,
            base,
            rng: Pcg64::seed_from_u64(0),
            target: vec![0.0; 0],
            act_buf: vec![0.0; m],
            goal_pos: Vector3::zeros(),
            goal_yaw: 0.0,
            start_pos: Vector3::zeros(),
            cube_half: half,
            steps: 0,
            held: 0,
            palm_home,
            wrist_pose: palm_home,
            obs_dim,
            fault_next_step: false,
            cfg,
        })
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn action_dim(&self) -> usize {
        self.map.dim()
    }
    pub fn config(&self) -> &CubeConfig {
        &self.cfg
    }
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn goal(&self) -> (Vector3<f64>, f64) {
        (self.goal_pos, self.goal_yaw)
    }
    pub fn cube_half(&self) -> f64 {
        self.cube_half
    }

    pub fn seed(&mut self, seed: u64) {
        self.rng = Pcg64::seed_from_u64(seed);
    }

    /// The next physics step fails (tests of error handling).
    pub fn inject_fault(&mut self) {
        self.fault_next_step = true;
    }

    fn tip_targets_world(&self, rho: f64) -> Vec<Vector3<f64>> {
        let z = grasp_height(&self.cfg.hand);
        ring(&self.cfg.hand, rho, z)
            .iter()
            .map(|t| (self.palm_home * nalgebra::Point3::from(*t)).coords)
            .collect()
    }

    pub fn reset(&mut self, obs: &mut [f32]) {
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
        self.world.place_palm(self.palm_home);
        self.wrist_pose = self.palm_home;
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
        let a = self.world.actuator_positions();
        self.target = self.map.target_from_actuators(&cfg.hand, &a);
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

    /// Apply one action (already validated: `action_dim` finite values in [-1, 1]).
    pub fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut {
        let cfg = self.cfg.clone();
        let hd = self.map.hand_dim();
        for (i, t) in self.target.iter_mut().enumerate() {
            let a = action[i] as f64;
            *t = match cfg.action_mode {
                ActionMode::Absolute => a,
                ActionMode::Delta => (*t + DELTA_SCALE * a).clamp(-1.0, 1.0),
            };
        }
        self.map
            .actuators(&cfg.hand, &self.target, &mut self.act_buf);
        self.world.set_actuator_targets(&self.act_buf);
        if cfg.wrist {
            let v = Vector3::new(
                action[hd] as f64,
                action[hd + 1] as f64,
                action[hd + 2] as f64,
            ) * WRIST_SPEED
                * cfg.control_dt;
            let yaw = action[hd + 3] as f64 * WRIST_YAW_RATE * cfg.control_dt;
            let p = self.wrist_pose;
            // Keep the wrist within 5 cm of home so the hand cannot wander off the table.
            let mut t = p.translation.vector + v;
            let home = self.palm_home.translation.vector;
            for i in 0..3 {
                t[i] = t[i].clamp(home[i] - 0.05, home[i] + 0.05);
            }
            let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * p.rotation;
            self.wrist_pose = Isometry3::from_parts(Translation3::from(t), rot);
            self.world.set_palm_target(self.wrist_pose);
        }
        if self.fault_next_step {
            self.fault_next_step = false;
            self.world.inject_fault();
        }
        self.world.steps(cfg.physics_steps());
        self.steps += 1;
        let mut out = StepOut::default();
        if self.world.physics_error().is_some() {
            out.truncated = true;
            out.info.physics_error = true;
            self.write_obs(obs);
            for v in obs.iter_mut() {
                if !v.is_finite() {
                    *v = 0.0;
                }
            }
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
        for a in w.actuator_positions() {
            put(a);
        }
        for a in w.actuator_targets() {
            put(a);
        }
        if self.cfg.wrist {
            let p = w.palm_pose();
            for v in p.translation.vector.iter() {
                put(*v);
            }
            let y = yaw_of(&p.rotation);
            put(y.cos());
            put(y.sin());
        }
        for v in self.goal_pos.iter() {
            put(*v);
        }
        put(self.goal_yaw.cos());
        put(self.goal_yaw.sin());
        if self.cfg.privileged {
            let n = self.cfg.hand.num_fingers();
            for k in 0..n {
                for v in w.tip_position(k).iter() {
                    put(*v);
                }
            }
            for k in 0..n {
                for v in w.tip_force(k).iter() {
                    put(*v);
                }
            }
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

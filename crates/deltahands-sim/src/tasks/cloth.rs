//! Cloth folding (`DeltaHands/ClothFold-v0`).
//!
//! A square cloth ([`crate::cloth`]) lies flat on the table under a palm-down hand that a
//! kinematic wrist carries over it (x, y, z at up to 0.1 m/s, yaw at up to 1 rad/s when
//! enabled), as the Franka arm carried the hand in the paper. The hand must fold the cloth
//! in half (one fold, the default) or in quarters (two perpendicular folds): pinch the
//! edge that moves, lift it, carry it over the fold line, place it and let go.
//!
//! The fold metric is SoftGym ClothFold's, generalised to two folds. Every particle maps to
//! its mirror image in the *anchor* part of the cloth, the part that stays: across the
//! cloth's y mid-line for one fold (the anchor is the +y half), and across both mid-lines
//! for two (the anchor is the +x, +y quarter). With `M` the particles outside the anchor
//! and `A` those in it, the fold error is
//! `p = mean_M |x_i - x_mirror(i)| + 1.2 mean_A |x_b - x_b(0)|`, zero for a perfect fold,
//! and the normalised performance `(p - p0) / (0 - p0)` (`p0` at the reset) is 1 for a
//! perfect fold and 0 for the flat cloth.

use deltahands_core::{Error, Hand, Problem, Result};
use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::cloth::{Cloth, ClothSpec};
use crate::control::{ActionMode, Control};
use crate::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
use crate::scene::{SceneSpec, TableSpec};
use crate::tasks::driver::{scrub, Driver};
use crate::tasks::{check_range, StepOut, Task, TaskInfo};
use crate::world::{PhysicsParams, Snapshot, World};

/// Reward coefficients (see the env docstring).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClothReward {
    /// Per unit of normalised-performance progress in a step (a potential-based form of
    /// SoftGym's `-p`).
    pub fold: f64,
    /// Per metre of mean distance from each grasp point (the two corners of the edge that
    /// moves) to its nearest fingertip, while no fingertip pair holds the cloth.
    pub reach: f64,
    /// Times the squared norm of the action.
    pub action: f64,
    /// Once, on success (which ends the episode).
    pub success: f64,
}

impl Default for ClothReward {
    fn default() -> Self {
        Self {
            fold: 10.0,
            reach: 1.0,
            action: 0.01,
            success: 10.0,
        }
    }
}

/// The task's configuration; every field has a documented default.
#[derive(Debug, Clone)]
pub struct ClothConfig {
    pub hand: Hand,
    pub control: Control,
    pub action_mode: ActionMode,
    /// The wrist's yaw is an action too (x, y, z always are).
    pub wrist_yaw: bool,
    /// Include the privileged observation terms.
    pub privileged: bool,
    /// Side of the downsampled particle grid in the observation (0: none; privileged).
    pub particle_grid: usize,
    /// Control period, s (20 Hz).
    pub control_dt: f64,
    /// Time limit in control steps; `None` picks the level's default
    /// ([`ClothConfig::time_limit`]).
    pub max_episode_steps: Option<usize>,
    pub physics: PhysicsParams,
    /// The cloth's nominal parameters (side, grid, stiffness, friction, pinch).
    pub cloth: ClothSpec,
    /// Ranges drawn per episode: side (m), stretch and bending compliance (m/N), areal
    /// density (kg/m^2), static friction with the table and the fingertips (kinetic is
    /// `kinetic_ratio` of it), initial yaw (rad) and centre offset (m).
    pub side: [f64; 2],
    pub stretch_compliance: [f64; 2],
    pub bend_compliance: [f64; 2],
    pub areal_density: [f64; 2],
    pub table_friction: [f64; 2],
    pub tip_friction: [f64; 2],
    pub kinetic_ratio: f64,
    pub yaw: f64,
    pub offset: f64,
    /// 1 (fold in half) or 2 (two perpendicular folds: quarters).
    pub folds: usize,
    /// Normalised performance that counts as folded.
    pub success_threshold: f64,
    /// Height of the fingertip centres above the table with the palm at home and the
    /// fingers at mid stroke, m.
    pub hover: f64,
    pub reward: ClothReward,
}

/// Control steps the scripted fold needs for one fold: the slowest of 100 seeded episodes
/// (paper-9, seeds 1000 to 1099: 76 on average, 83 at most; see the README). The default
/// time limit is 1.5 times it per fold (two folds: extrapolated, no scripted second fold).
pub const SCRIPTED_STEPS_PER_FOLD: f64 = 83.0;

/// How far the wrist may carry the palm from home: x and y, m each way; z down and up, m.
pub const CLOTH_WRIST_XY: f64 = 0.07;
pub const CLOTH_WRIST_DOWN: f64 = 0.035;
pub const CLOTH_WRIST_UP: f64 = 0.06;

impl ClothConfig {
    pub fn new(hand: Hand) -> ClothConfig {
        ClothConfig {
            hand,
            control: Control::Actuators,
            action_mode: ActionMode::Absolute,
            wrist_yaw: false,
            privileged: true,
            particle_grid: 0,
            control_dt: 0.05,
            max_episode_steps: None,
            physics: PhysicsParams::default(),
            cloth: ClothSpec::default(),
            side: [0.085, 0.095],
            stretch_compliance: [5e-8, 2e-7],
            bend_compliance: [0.3, 3.0],
            areal_density: [0.15, 0.3],
            table_friction: [0.5, 0.7],
            tip_friction: [0.8, 1.0],
            kinetic_ratio: 0.85,
            yaw: 0.05,
            offset: 0.003,
            folds: 1,
            success_threshold: 0.8,
            hover: 0.015,
            reward: ClothReward::default(),
        }
    }

    pub fn physics_steps(&self) -> usize {
        (self.control_dt / self.physics.schedule.dt)
            .round()
            .max(1.0) as usize
    }

    /// The time limit in control steps: `max_episode_steps`, or 1.5 times the scripted
    /// fold's need per fold.
    pub fn time_limit(&self) -> usize {
        self.max_episode_steps
            .unwrap_or_else(|| (1.5 * SCRIPTED_STEPS_PER_FOLD * self.folds as f64).ceil() as usize)
    }

    fn check(&self) -> Result<()> {
        let mut p = Vec::new();
        check_range(&mut p, "side", self.side, 0.02, 0.2);
        check_range(
            &mut p,
            "stretch_compliance",
            self.stretch_compliance,
            0.0,
            1e-3,
        );
        check_range(&mut p, "bend_compliance", self.bend_compliance, 0.0, 100.0);
        check_range(&mut p, "areal_density", self.areal_density, 0.01, 5.0);
        check_range(&mut p, "table_friction", self.table_friction, 0.0, 5.0);
        check_range(&mut p, "tip_friction", self.tip_friction, 0.0, 5.0);
        if !(self.kinetic_ratio.is_finite()
            && self.kinetic_ratio > 0.0
            && self.kinetic_ratio <= 1.0)
        {
            p.push(Problem::new(
                "kinetic_ratio",
                format!("must be in (0, 1], got {}", self.kinetic_ratio),
            ));
        }
        for (name, v) in [("yaw", self.yaw), ("offset", self.offset)] {
            if !(v.is_finite() && v >= 0.0) {
                p.push(Problem::new(
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        if !(self.hover.is_finite() && self.hover > 0.0 && self.hover < 0.05) {
            p.push(Problem::new(
                "hover",
                format!("must be in (0, 0.05) m, got {}", self.hover),
            ));
        }
        if !matches!(self.folds, 1 | 2) {
            p.push(Problem::new(
                "folds",
                format!("allowed: 1, 2; got {}", self.folds),
            ));
        }
        if !(self.success_threshold > 0.0 && self.success_threshold <= 1.0) {
            p.push(Problem::new(
                "success_threshold",
                format!("must be in (0, 1], got {}", self.success_threshold),
            ));
        }
        if self.cloth.n < 4 || !self.cloth.n.is_multiple_of(2) || self.cloth.n > 64 {
            p.push(Problem::new(
                "cloth.n",
                format!(
                    "particles per side must be even, 4 to 64; got {}",
                    self.cloth.n
                ),
            ));
        }
        if self.particle_grid > self.cloth.n || self.particle_grid == 1 {
            p.push(Problem::new(
                "particle_grid",
                format!(
                    "must be 0 (none) or 2 to the particles per side ({}), got {}",
                    self.cloth.n, self.particle_grid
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
                "the cloth task needs at least 2 fingers (a pinch is two fingertips)",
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
pub fn observation_layout(cfg: &ClothConfig) -> Vec<(&'static str, usize, bool)> {
    let mut v = Driver::hand_layout(&cfg.hand, true);
    v.push(("folds", 1, false));
    v.push(("cloth_keypoints", 27, false));
    if cfg.privileged {
        v.extend(Driver::tips_layout(&cfg.hand));
        v.push(("held_particles", cfg.hand.num_fingers(), true));
        if cfg.particle_grid > 0 {
            v.push((
                "particle_grid",
                3 * cfg.particle_grid * cfg.particle_grid,
                true,
            ));
        }
    }
    v
}

/// What one step reports besides observation and reward.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ClothInfo {
    pub is_success: bool,
    pub physics_error: bool,
    /// Some fingertip pair holds the cloth between them (a pinch that can lift).
    pub pinched: bool,
    /// No fingertip holds any particle.
    pub released: bool,
    /// `(p - p0) / (0 - p0)`: 1 for a perfect fold, 0 flat.
    pub normalized_performance: f64,
    /// The fold error `p`, m.
    pub fold_error: f64,
    /// Particles held by the fingertips.
    pub held: f64,
    /// Largest stretch of a cloth link (relative).
    pub max_stretch: f64,
}

impl TaskInfo for ClothInfo {
    const FLAGS: &'static [&'static str] = &["is_success", "physics_error", "pinched", "released"];
    const VALUES: &'static [&'static str] = &[
        "normalized_performance",
        "fold_error",
        "held",
        "max_stretch",
    ];
    fn flag(&self, k: usize) -> bool {
        [
            self.is_success,
            self.physics_error,
            self.pinched,
            self.released,
        ][k]
    }
    fn value(&self, k: usize) -> f64 {
        [
            self.normalized_performance,
            self.fold_error,
            self.held,
            self.max_stretch,
        ][k]
    }
    fn set_physics_error(&mut self) {
        self.physics_error = true;
    }
}

/// The fold's particle pairing: for each particle its mirror in the anchor part, or itself
/// when it is in the anchor part.
pub fn mirror_map(n: usize, folds: usize) -> Vec<usize> {
    let mut m = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let jj = j.max(n - 1 - j);
            let ii = if folds >= 2 { i.max(n - 1 - i) } else { i };
            m.push(jj * n + ii);
        }
    }
    m
}

/// SoftGym's fold error over a mirror map: mean distance of the moving particles to their
/// mirrors plus 1.2 times the mean displacement of the anchor part from `rest`, m.
pub fn fold_error(x: &[Vector3<f32>], rest: &[Vector3<f32>], mirror: &[usize]) -> f64 {
    let (mut dm, mut nm, mut da, mut na) = (0.0, 0usize, 0.0, 0usize);
    for (i, &j) in mirror.iter().enumerate() {
        if i == j {
            da += (x[i] - rest[i]).norm() as f64;
            na += 1;
        } else {
            dm += (x[i] - x[j]).norm() as f64;
            nm += 1;
        }
    }
    dm / nm.max(1) as f64 + 1.2 * da / na.max(1) as f64
}

/// Grid indices of the keypoints: corners, edge midpoints and centre, as (i, j) fractions
/// of the side in order (0,0) (1,0) (0,1) (1,1), (0.5,0) (0,0.5) (1,0.5) (0.5,1), (0.5,0.5).
const KEYPOINTS: [(f64, f64); 9] = [
    (0.0, 0.0),
    (1.0, 0.0),
    (0.0, 1.0),
    (1.0, 1.0),
    (0.5, 0.0),
    (0.0, 0.5),
    (1.0, 0.5),
    (0.5, 1.0),
    (0.5, 0.5),
];

/// One cloth world with its task state.
pub struct ClothEnv {
    cfg: std::sync::Arc<ClothConfig>,
    driver: Driver,
    world: World,
    base: Snapshot,
    rng: Pcg64,
    palm_home: Isometry3<f64>,
    mirror: Vec<usize>,
    rest: Vec<Vector3<f32>>,
    p0: f64,
    last_norm: f64,
    steps: usize,
    obs_dim: usize,
}

impl ClothEnv {
    pub fn config(&self) -> &ClothConfig {
        &self.cfg
    }

    pub fn cloth(&self) -> &Cloth {
        self.world.cloth().expect("the cloth task has a cloth")
    }

    /// Mean of a few particles around grid fraction (u, v) (a keypoint), m.
    pub fn keypoint(&self, u: f64, v: f64) -> Vector3<f64> {
        let c = self.cloth();
        let n = c.spec.n;
        let i = ((u * (n - 1) as f64).round() as usize).min(n - 1);
        let j = ((v * (n - 1) as f64).round() as usize).min(n - 1);
        // Midpoints fall between two particles when n is even: average the neighbours.
        let i2 = if u == 0.5 { (n / 2 - 1, n / 2) } else { (i, i) };
        let j2 = if v == 0.5 { (n / 2 - 1, n / 2) } else { (j, j) };
        let x = c.positions();
        let mut s = Vector3::zeros();
        for ii in [i2.0, i2.1] {
            for jj in [j2.0, j2.1] {
                s += x[c.index(ii, jj)].cast::<f64>();
            }
        }
        s / 4.0
    }

    /// The two grasp points of the current fold: the corners of the edge that moves.
    pub fn grasp_points(&self) -> [Vector3<f64>; 2] {
        [self.keypoint(0.0, 0.0), self.keypoint(1.0, 0.0)]
    }

    pub fn normalized_performance(&self) -> f64 {
        let p = fold_error(self.cloth().positions(), &self.rest, &self.mirror);
        (p - self.p0) / (0.0 - self.p0)
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let w = &self.world;
        let mut i = 0;
        let mut put = |v: f64| {
            obs[i] = v as f32;
            i += 1;
        };
        self.driver.write_hand(w, &mut put);
        put(self.cfg.folds as f64);
        for (u, v) in KEYPOINTS {
            for c in self.keypoint(u, v).iter() {
                put(*c);
            }
        }
        if self.cfg.privileged {
            Driver::write_tips(w, &mut put);
            let cloth = self.cloth();
            let n = self.cfg.hand.num_fingers();
            let mut held = vec![0usize; n];
            for a in cloth.attachments() {
                held[a.tip] += 1;
            }
            for h in held {
                put(h as f64);
            }
            let g = self.cfg.particle_grid;
            if g > 0 {
                let m = cloth.spec.n;
                let x = cloth.positions();
                for jj in 0..g {
                    for ii in 0..g {
                        let i = (ii * (m - 1) + (g - 1) / 2) / (g - 1);
                        let j = (jj * (m - 1) + (g - 1) / 2) / (g - 1);
                        for c in x[cloth.index(i, j)].iter() {
                            put(*c as f64);
                        }
                    }
                }
            }
        }
        debug_assert_eq!(i, self.obs_dim);
    }
}

impl Task for ClothEnv {
    type Config = ClothConfig;
    type Info = ClothInfo;

    fn new(cfg: std::sync::Arc<ClothConfig>) -> Result<ClothEnv> {
        cfg.check()?;
        let mut driver = Driver::new(&cfg.hand, cfg.control.clone(), cfg.action_mode, true)?;
        if !cfg.wrist_yaw {
            driver = driver.without_wrist_yaw();
        }
        driver.set_wrist_limits(
            [-CLOTH_WRIST_XY, -CLOTH_WRIST_XY, -CLOTH_WRIST_DOWN],
            [CLOTH_WRIST_XY, CLOTH_WRIST_XY, CLOTH_WRIST_UP],
        );
        let scene = SceneSpec {
            table: Some(TableSpec {
                height: 0.0,
                friction: 0.5,
            }),
            objects: Vec::new(),
            thread: None,
        };
        let mut world = World::new(cfg.hand.clone(), &scene, cfg.physics)?;
        let palm_home = palm_down_at(&cfg.hand, [0.0, 0.0], cfg.hover);
        world.place_palm(palm_home);
        let cloth = Cloth::new(cfg.cloth, Vector3::zeros(), 0.0);
        let rest = cloth.positions().to_vec();
        world.set_cloth(Some(cloth));
        let base = world.snapshot();
        let obs_dim = observation_layout(&cfg).iter().map(|t| t.1).sum();
        let n = cfg.cloth.n;
        Ok(ClothEnv {
            driver,
            world,
            base,
            rng: Pcg64::seed_from_u64(0),
            palm_home,
            mirror: mirror_map(n, cfg.folds),
            rest,
            p0: 1.0,
            last_norm: 0.0,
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
        let mut draw = |r: [f64; 2]| self.rng.random_range(r[0]..=r[1]);
        let mut spec = cfg.cloth;
        spec.side = draw(cfg.side);
        spec.stretch_compliance = draw(cfg.stretch_compliance);
        spec.bend_compliance = draw(cfg.bend_compliance);
        spec.areal_density = draw(cfg.areal_density);
        let mu = draw(cfg.table_friction);
        spec.table_friction = [mu, mu * cfg.kinetic_ratio];
        let mu = draw(cfg.tip_friction);
        spec.tip_friction = [mu, mu * cfg.kinetic_ratio];
        let yaw = draw([-cfg.yaw, cfg.yaw]);
        let centre = Vector3::new(
            draw([-cfg.offset, cfg.offset]),
            draw([-cfg.offset, cfg.offset]),
            0.5 * spec.thickness,
        );
        let cloth = Cloth::new(spec, centre, yaw);
        self.rest = cloth.positions().to_vec();
        self.world.set_cloth(Some(cloth));
        self.driver.place_palm(&mut self.world, self.palm_home);
        // Fingers spread at mid stroke, hovering over the cloth.
        let z = grasp_height(&cfg.hand);
        let open = actuators_for_tips(&cfg.hand, &ring(&cfg.hand, 0.035, z));
        self.world.place_actuators(&open);
        self.world.steps(2);
        self.driver.start(&self.world);
        self.p0 = fold_error(&self.rest, &self.rest, &self.mirror).max(1e-9);
        self.last_norm = self.normalized_performance();
        self.steps = 0;
        self.write_obs(obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut<ClothInfo> {
        let cfg = self.cfg.clone();
        let failed = self
            .driver
            .step(&mut self.world, action, cfg.control_dt, cfg.physics_steps());
        self.steps += 1;
        let mut out = StepOut::<ClothInfo>::default();
        if failed {
            out.truncated = true;
            out.info.physics_error = true;
            self.write_obs(obs);
            scrub(obs);
            return out;
        }
        let rw = cfg.reward;
        let cloth = self.cloth();
        let p = fold_error(cloth.positions(), &self.rest, &self.mirror);
        let norm = (p - self.p0) / (0.0 - self.p0);
        let held = cloth.attachments().len();
        let pinched = cloth.pinched_by_pair();
        let mut r = rw.fold * (norm - self.last_norm);
        self.last_norm = norm;
        if !pinched {
            let n = cfg.hand.num_fingers();
            let tips: Vec<Vector3<f64>> = (0..n).map(|k| self.world.tip_position(k)).collect();
            let gap: f64 = self
                .grasp_points()
                .iter()
                .map(|g| {
                    tips.iter()
                        .map(|t| (t - g).norm())
                        .fold(f64::INFINITY, f64::min)
                })
                .sum::<f64>()
                / 2.0;
            r -= rw.reach * gap;
        }
        let a2: f64 = action.iter().map(|a| (*a as f64).powi(2)).sum();
        r -= rw.action * a2;
        out.info.normalized_performance = norm;
        out.info.fold_error = p;
        out.info.held = held as f64;
        out.info.pinched = pinched;
        out.info.released = held == 0;
        out.info.max_stretch = self.cloth().stretch().0;
        if norm >= cfg.success_threshold && held == 0 {
            r += rw.success;
            out.info.is_success = true;
            out.terminated = true;
        }
        if !out.terminated && self.steps >= cfg.time_limit() {
            out.truncated = true;
        }
        out.reward = r;
        self.write_obs(obs);
        out
    }
}

/// The palm pose at home for a config (over the cloth's nominal centre).
pub fn palm_home(cfg: &ClothConfig) -> Isometry3<f64> {
    palm_down_at(&cfg.hand, [0.0, 0.0], cfg.hover)
}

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

use deltahands_core::{Hand, Problem, Result};
use nalgebra::{Isometry3, Vector3};
use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::cloth::{Cloth, ClothSpec};
use crate::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
use crate::scene::{SceneSpec, TableSpec};
use crate::tasks::{
    check_fingers, check_range, Cx, Drawable, ObsWriter, Part, Score, Task, TaskConfig, TaskEnv,
    TaskInfo, Term, Value, Wrist,
};
use crate::world::World;

/// Reward coefficients (see the env docstring).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothReward {
    /// Per unit of normalised-performance progress in a step (a potential-based form of
    /// SoftGym's `-p`).
    pub fold: f64,
    /// Per metre of mean distance from each grasp point (the two corners of the edge that
    /// moves) to its nearest fingertip, while no fingertip pair holds the cloth.
    pub reach: f64,
    /// Once, on success (which ends the episode).
    pub success: f64,
}

impl Default for ClothReward {
    fn default() -> Self {
        Self {
            fold: 10.0,
            reach: 1.0,
            success: 10.0,
        }
    }
}

/// The cloth's parameters that stay the same from episode to episode (the others are drawn
/// per episode from the task's ranges).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothModel {
    /// Particles per side (even, 4 to 64).
    pub n: usize,
    /// XPBD compliance of the shear (cell diagonal) links, m/N.
    pub shear_compliance: f64,
    /// Thickness (twice a particle's collision radius), m.
    pub thickness: f64,
    /// Velocity damping, 1/s.
    pub damping: f64,
    /// Substep, s.
    pub substep: f64,
    /// Constraint passes per substep.
    pub iterations: usize,
    /// Least squeeze force for a pinch, N.
    pub pinch_force: f64,
    /// A particle attaches only within this gap of the tip's surface, m.
    pub pinch_reach: f64,
}

impl Default for ClothModel {
    fn default() -> Self {
        let s = ClothSpec::default();
        Self {
            n: s.n,
            shear_compliance: s.shear_compliance,
            thickness: s.thickness,
            damping: s.damping,
            substep: s.substep,
            iterations: s.iterations,
            pinch_force: s.pinch_force,
            pinch_reach: s.pinch_reach,
        }
    }
}

impl ClothModel {
    /// The cloth's full parameters with these fixed ones and the nominal drawn ones.
    pub fn spec(&self) -> ClothSpec {
        ClothSpec {
            n: self.n,
            shear_compliance: self.shear_compliance,
            thickness: self.thickness,
            damping: self.damping,
            substep: self.substep,
            iterations: self.iterations,
            pinch_force: self.pinch_force,
            pinch_reach: self.pinch_reach,
            ..ClothSpec::default()
        }
    }
}

/// The cloth task's own parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothParams {
    /// The wrist's yaw rate is an action too (up to 1 rad/s; x, y, z velocity always are).
    pub wrist_yaw: bool,
    /// 1 (fold in half) or 2 (two perpendicular folds: quarters).
    pub folds: usize,
    /// Side of the downsampled particle grid in the observation (0: none; privileged).
    pub particle_grid: usize,
    /// The cloth's fixed parameters (grid, shear compliance, thickness, substeps, pinch);
    /// the per-episode ones are drawn from the ranges below.
    pub cloth: ClothModel,
    /// Side range, m.
    pub side: [f64; 2],
    /// Stretch compliance range, m/N.
    pub stretch_compliance: [f64; 2],
    /// Bending compliance range, m/N.
    pub bend_compliance: [f64; 2],
    /// Areal density range, kg/m^2.
    pub areal_density: [f64; 2],
    /// Static friction range with the table (kinetic is `kinetic_ratio` of it).
    pub table_friction: [f64; 2],
    /// Static friction range with the fingertips.
    pub tip_friction: [f64; 2],
    /// Kinetic over static friction.
    pub kinetic_ratio: f64,
    /// Initial yaw half-range, rad.
    pub yaw: f64,
    /// Initial centre offset half-range, m.
    pub offset: f64,
    /// Normalised performance that counts as folded.
    pub success_threshold: f64,
    /// Height of the fingertip centres above the table with the palm at home and the
    /// fingers at mid stroke, m.
    pub hover: f64,
    pub reward: ClothReward,
}

impl Default for ClothParams {
    fn default() -> Self {
        Self {
            wrist_yaw: false,
            folds: 1,
            particle_grid: 0,
            cloth: ClothModel::default(),
            side: [0.085, 0.095],
            stretch_compliance: [5e-8, 2e-7],
            bend_compliance: [0.3, 3.0],
            areal_density: [0.15, 0.3],
            table_friction: [0.5, 0.7],
            tip_friction: [0.8, 1.0],
            kinetic_ratio: 0.85,
            yaw: 0.05,
            offset: 0.003,
            success_threshold: 0.8,
            hover: 0.015,
            reward: ClothReward::default(),
        }
    }
}

/// The cloth task's configuration.
pub type ClothConfig = TaskConfig<ClothParams>;
/// One cloth world.
pub type ClothEnv = TaskEnv<ClothTask>;

/// Control steps the scripted fold needs for one fold: the slowest of 100 seeded episodes
/// (paper-9, seeds 1000 to 1099: 76 on average, 83 at most; see docs/cloth.md). The default
/// time limit is 1.5 times it per fold. For two folds that is 249 steps, 1.6 times what the
/// scripted two-fold gait takes (at most 152 steps on the same seeds; docs/cloth.md).
pub const SCRIPTED_STEPS_PER_FOLD: f64 = 83.0;

/// How far the wrist may carry the palm from home: x and y, m each way; z down and up, m.
pub const CLOTH_WRIST_XY: f64 = 0.07;
pub const CLOTH_WRIST_DOWN: f64 = 0.035;
pub const CLOTH_WRIST_UP: f64 = 0.06;

/// What one step reports besides observation, reward and `is_success`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ClothInfo {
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
    const FLAGS: &'static [&'static str] = &["pinched", "released"];
    const VALUES: &'static [&'static str] = &[
        "normalized_performance",
        "fold_error",
        "held",
        "max_stretch",
    ];
    fn flag(&self, k: usize) -> bool {
        [self.pinched, self.released][k]
    }
    fn value(&self, k: usize) -> f64 {
        [
            self.normalized_performance,
            self.fold_error,
            self.held,
            self.max_stretch,
        ][k]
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

/// The cloth task's state: the fold's pairing and the episode's reference.
#[derive(Serialize, Deserialize)]
pub struct ClothTask {
    palm_home: Isometry3<f64>,
    mirror: Vec<usize>,
    rest: Vec<Vector3<f32>>,
    p0: f64,
    last_norm: f64,
}

impl Task for ClothTask {
    type Params = ClothParams;
    type Info = ClothInfo;
    const NAME: &'static str = "cloth";
    const ID: &'static str = "DeltaHands/ClothFold-v0";

    fn check_state(&self, d: &Self) -> std::result::Result<(), String> {
        let n = self.rest.len();
        if d.mirror.len() != self.mirror.len()
            || d.rest.len() != n
            || d.mirror.iter().any(|&j| j >= n)
            || d.rest.iter().any(|x| x.norm() > 10.0)
        {
            return Err("its fold's particles are not this cloth's".into());
        }
        Ok(())
    }

    fn check(cfg: &ClothConfig, p: &mut Vec<Problem>) {
        let t = &cfg.task;
        check_range(p, "side", t.side, 0.02, 0.2);
        check_range(p, "stretch_compliance", t.stretch_compliance, 0.0, 1e-3);
        check_range(p, "bend_compliance", t.bend_compliance, 0.0, 100.0);
        check_range(p, "areal_density", t.areal_density, 0.01, 5.0);
        check_range(p, "table_friction", t.table_friction, 0.0, 5.0);
        check_range(p, "tip_friction", t.tip_friction, 0.0, 5.0);
        if !(t.kinetic_ratio.is_finite() && t.kinetic_ratio > 0.0 && t.kinetic_ratio <= 1.0) {
            p.push(Problem::new(
                "kinetic_ratio",
                format!("must be in (0, 1], got {}", t.kinetic_ratio),
            ));
        }
        for (name, v) in [("yaw", t.yaw), ("offset", t.offset)] {
            if !(v.is_finite() && v >= 0.0) {
                p.push(Problem::new(
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        if !(t.hover.is_finite() && t.hover > 0.0 && t.hover < 0.05) {
            p.push(Problem::new(
                "hover",
                format!("must be in (0, 0.05) m, got {}", t.hover),
            ));
        }
        if !matches!(t.folds, 1 | 2) {
            p.push(Problem::new(
                "folds",
                format!("allowed: 1, 2; got {}", t.folds),
            ));
        }
        if !(t.success_threshold > 0.0 && t.success_threshold <= 1.0) {
            p.push(Problem::new(
                "success_threshold",
                format!("must be in (0, 1], got {}", t.success_threshold),
            ));
        }
        if t.cloth.n < 4 || !t.cloth.n.is_multiple_of(2) || t.cloth.n > 64 {
            p.push(Problem::new(
                "cloth.n",
                format!(
                    "particles per side must be even, 4 to 64; got {}",
                    t.cloth.n
                ),
            ));
        }
        if t.particle_grid > t.cloth.n || t.particle_grid == 1 {
            p.push(Problem::new(
                "particle_grid",
                format!(
                    "must be 0 (none) or 2 to the particles per side ({}), got {}",
                    t.cloth.n, t.particle_grid
                ),
            ));
        }
        check_fingers(p, &cfg.hand, "cloth", 2, " (a pinch is two fingertips)");
    }

    fn wrist(cfg: &ClothConfig) -> Wrist {
        Wrist::On {
            yaw: cfg.task.wrist_yaw,
            low: [-CLOTH_WRIST_XY, -CLOTH_WRIST_XY, -CLOTH_WRIST_DOWN],
            high: [CLOTH_WRIST_XY, CLOTH_WRIST_XY, CLOTH_WRIST_UP],
        }
    }

    fn default_time_limit(cfg: &ClothConfig) -> usize {
        (1.5 * SCRIPTED_STEPS_PER_FOLD * cfg.task.folds as f64).ceil() as usize
    }

    fn terms(cfg: &ClothConfig) -> Vec<Term> {
        let g = cfg.task.particle_grid;
        let mut v = vec![
            Term::public("folds", 1),
            Term::public("cloth_keypoints", 27),
            Term::privileged("held_particles", cfg.hand.num_fingers()),
        ];
        if g > 0 {
            v.push(Term::privileged("particle_grid", 3 * g * g));
        }
        v
    }

    fn build(cfg: &ClothConfig) -> Result<(World, ClothTask)> {
        let t = &cfg.task;
        let scene = SceneSpec {
            table: Some(TableSpec {
                height: 0.0,
                friction: 0.5,
            }),
            objects: Vec::new(),
            thread: None,
        };
        let mut world = World::new(cfg.hand.clone(), &scene, cfg.common.physics)?;
        let palm_home = palm_home(cfg);
        world.place_palm(palm_home);
        let cloth = Cloth::new(t.cloth.spec(), Vector3::zeros(), 0.0);
        let rest = cloth.positions().to_vec();
        world.set_cloth(Some(cloth));
        Ok((
            world,
            ClothTask {
                palm_home,
                mirror: mirror_map(t.cloth.n, t.folds),
                rest,
                p0: 1.0,
                last_norm: 0.0,
            },
        ))
    }

    fn reset(&mut self, cx: &mut Cx<ClothParams>, rng: &mut Pcg64) {
        let cfg = cx.cfg.clone();
        let t = &cfg.task;
        let mut draw = |r: [f64; 2]| rng.random_range(r[0]..=r[1]);
        let mut spec = t.cloth.spec();
        spec.side = draw(t.side);
        spec.stretch_compliance = draw(t.stretch_compliance);
        spec.bend_compliance = draw(t.bend_compliance);
        spec.areal_density = draw(t.areal_density);
        let mu = draw(t.table_friction);
        spec.table_friction = [mu, mu * t.kinetic_ratio];
        let mu = draw(t.tip_friction);
        spec.tip_friction = [mu, mu * t.kinetic_ratio];
        let yaw = draw([-t.yaw, t.yaw]);
        let centre = Vector3::new(
            draw([-t.offset, t.offset]),
            draw([-t.offset, t.offset]),
            0.5 * spec.thickness,
        );
        let cloth = Cloth::new(spec, centre, yaw);
        self.rest = cloth.positions().to_vec();
        cx.world.set_cloth(Some(cloth));
        cx.driver.place_palm(&mut cx.world, self.palm_home);
        // Fingers spread at mid stroke, hovering over the cloth.
        let z = grasp_height(&cfg.hand);
        let open = actuators_for_tips(&cfg.hand, &ring(&cfg.hand, 0.035, z));
        cx.world.place_actuators(&open);
        cx.world.steps(2);
        self.p0 = fold_error(&self.rest, &self.rest, &self.mirror).max(1e-9);
        self.last_norm = self.normalized_performance(&cx.world);
    }

    fn score(&mut self, cx: &Cx<ClothParams>) -> Score<ClothInfo> {
        let t = &cx.cfg.task;
        let rw = t.reward;
        let cloth = cloth(&cx.world);
        let p = fold_error(cloth.positions(), &self.rest, &self.mirror);
        let norm = (p - self.p0) / (0.0 - self.p0);
        let held = cloth.attachments().len();
        let pinched = cloth.pinched_by_pair();
        let mut r = rw.fold * (norm - self.last_norm);
        self.last_norm = norm;
        if !pinched {
            let n = cx.cfg.hand.num_fingers();
            let gap: f64 = grasp_points(&cx.world)
                .iter()
                .map(|g| {
                    (0..n)
                        .map(|k| (cx.world.tip_position(k) - g).norm())
                        .fold(f64::INFINITY, f64::min)
                })
                .sum::<f64>()
                / 2.0;
            r -= rw.reach * gap;
        }
        let mut out = Score::<ClothInfo>::default();
        out.info.normalized_performance = norm;
        out.info.fold_error = p;
        out.info.held = held as f64;
        out.info.pinched = pinched;
        out.info.released = held == 0;
        out.info.max_stretch = cloth.stretch().0;
        if norm >= t.success_threshold && held == 0 {
            r += rw.success;
            out.success = true;
            out.terminated = true;
        }
        out.reward = r;
        out
    }

    fn observe(&self, cx: &Cx<ClothParams>, part: Part, w: &mut ObsWriter) {
        let c = cloth(&cx.world);
        match part {
            Part::Public => {
                w.term("folds");
                w.put(cx.cfg.task.folds as f64);
                w.term("cloth_keypoints");
                for (u, v) in KEYPOINTS {
                    w.put_all(keypoint(c, u, v).iter().copied());
                }
            }
            Part::Privileged => {
                w.term("held_particles");
                for &h in &held_per_tip(c)[..cx.cfg.hand.num_fingers()] {
                    w.put(h as f64);
                }
                let g = cx.cfg.task.particle_grid;
                if g > 0 {
                    w.term("particle_grid");
                    let m = c.spec.n;
                    let x = c.positions();
                    for jj in 0..g {
                        for ii in 0..g {
                            let i = (ii * (m - 1) + (g - 1) / 2) / (g - 1);
                            let j = (jj * (m - 1) + (g - 1) / 2) / (g - 1);
                            w.put_all(x[c.index(i, j)].iter().map(|v| *v as f64));
                        }
                    }
                }
            }
        }
    }

    fn state(&self, cx: &Cx<ClothParams>) -> Vec<(&'static str, Value)> {
        let w = &cx.world;
        let c = cloth(w);
        let held = &held_per_tip(c)[..w.hand().num_fingers()];
        vec![
            (
                "grasp_points",
                Value::Rows(
                    grasp_points(w)
                        .iter()
                        .map(|p| p.as_slice().to_vec())
                        .collect(),
                ),
            ),
            ("side", Value::Float(c.spec.side)),
            (
                "normalized_performance",
                Value::Float(self.normalized_performance(w)),
            ),
            (
                "held",
                Value::Ints(held.iter().map(|&h| h as i64).collect()),
            ),
            ("pinched", Value::Bool(c.pinched_by_pair())),
            (
                "palm",
                Value::Floats(w.palm_pose().translation.vector.as_slice().to_vec()),
            ),
            (
                "palm_home",
                Value::Floats(self.palm_home.translation.vector.as_slice().to_vec()),
            ),
        ]
    }

    /// Nothing of its own: the world draws the cloth.
    fn draw(&self, _cx: &Cx<ClothParams>) -> Vec<Drawable> {
        Vec::new()
    }

    /// The default cloth flat on the table, the four fingertips pressing on it (the cloth
    /// task before a pinch).
    fn ceiling_world(hand: &Hand) -> Result<World> {
        let scene = SceneSpec {
            table: Some(Default::default()),
            objects: Vec::new(),
            thread: None,
        };
        let mut w = World::new(hand.clone(), &scene, Default::default())?;
        let r = hand.spec().tip.radius;
        w.place_palm(palm_down_at(hand, [0.0, 0.0], r - 0.0003));
        let spec = ClothSpec::default();
        let centre = Vector3::new(0.0, 0.0, 0.5 * spec.thickness);
        w.set_cloth(Some(Cloth::new(spec, centre, 0.0)));
        let z = grasp_height(hand);
        w.place_actuators(&actuators_for_tips(hand, &ring(hand, 0.035, z)));
        w.steps((0.5 / w.params().schedule.dt) as usize);
        Ok(w)
    }
}

fn cloth(w: &World) -> &Cloth {
    w.cloth().expect("the cloth task has a cloth")
}

fn held_per_tip(c: &Cloth) -> [usize; deltahands_core::hand::MAX_FINGERS] {
    let mut held = [0usize; deltahands_core::hand::MAX_FINGERS];
    for a in c.attachments() {
        held[a.tip] += 1;
    }
    held
}

/// Mean of a few particles around grid fraction (u, v) (a keypoint), m.
pub fn keypoint(c: &Cloth, u: f64, v: f64) -> Vector3<f64> {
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
pub fn grasp_points(w: &World) -> [Vector3<f64>; 2] {
    let c = cloth(w);
    [keypoint(c, 0.0, 0.0), keypoint(c, 1.0, 0.0)]
}

impl ClothTask {
    pub fn normalized_performance(&self, w: &World) -> f64 {
        let p = fold_error(cloth(w).positions(), &self.rest, &self.mirror);
        (p - self.p0) / (0.0 - self.p0)
    }
}

/// The palm pose at home for a config (over the cloth's nominal centre).
pub fn palm_home(cfg: &ClothConfig) -> Isometry3<f64> {
    palm_down_at(&cfg.hand, [0.0, 0.0], cfg.task.hover)
}

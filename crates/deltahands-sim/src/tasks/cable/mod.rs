//! Cable arrangement (`DeltaHands/CableArrange-v0`), the paper's third manipulation task.
//!
//! A cable ([`crate::cable`]) lies loose on the table (an S, a hook or a U, or with
//! `start = "loop"` a self-crossing loop; [`shapes`]) under a palm-down hand that a
//! kinematic wrist carries over it, as for the cloth. With `goal = "straight"` (default) the
//! hand must straighten it; with `goal = "shape"` lay it along a goal curve.
//!
//! The measures are SoftGym's. Straight (RopeFlatten): the end-to-end distance `e`, and the
//! normalised performance `(e - e0) / (L - e0)` (`e0` at the reset, `L` the cable's
//! length): 0 at the start, 1 straight. Shape (RopeConfiguration): the mean distance `p` of
//! the particles to the goal's (the nearer of the two end-to-end pairings: a cable has no
//! head), normalised `(p - p0) / (0 - p0)`.

pub mod shapes;

use deltahands_core::{Hand, Problem, Result};
use nalgebra::{Isometry3, Vector3};
use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::cable::{Cable, CableRanges, CableSpec, V};
use crate::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
use crate::scene::{SceneSpec, TableSpec};
use crate::tasks::{
    check_fingers, check_positive, check_range, Cx, Drawable, ObsWriter, Part, Score, Task,
    TaskConfig, TaskEnv, TaskInfo, Term, Value, Wrist,
};
use crate::world::World;
pub use shapes::Start;

/// What the cable must be made into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Goal {
    /// Straight (default).
    Straight,
    /// Along a goal curve drawn per episode.
    Shape,
}

/// Reward coefficients (see the env docstring).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableReward {
    /// Per unit of normalised-performance progress in a step (potential-based).
    pub progress: f64,
    /// Per metre from the nearer cable end to its nearest fingertip, while no fingertip
    /// holds the cable.
    pub reach: f64,
    /// Once, on success (which ends the episode).
    pub success: f64,
}

impl Default for CableReward {
    fn default() -> Self {
        Self {
            progress: 10.0,
            reach: 1.0,
            success: 10.0,
        }
    }
}

/// The cable task's own parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CableParams {
    /// The wrist's yaw rate is an action too (up to 1 rad/s; x, y, z velocity always are).
    pub wrist_yaw: bool,
    /// The start shapes: `loose` (S, hook or U), `s`, `hook`, `u` or `loop`.
    pub start: Start,
    /// `straight` or `shape`.
    pub goal: Goal,
    /// Keypoints along the cable in the observation, ends included (at least 2).
    pub keypoints: usize,
    /// The cable's parameters that stay from episode to episode (particles, radius,
    /// self-friction, substeps, pinch); length, mass, stiffness and friction are drawn
    /// from `ranges`.
    pub cable: CableSpec,
    pub ranges: CableRanges,
    /// Half-range of the start shape's centroid in x and y, m.
    pub offset: f64,
    /// Normalised performance that counts as done.
    pub success_threshold: f64,
    /// Height of the fingertip centres above the table with the palm at home and the
    /// fingers at mid stroke, m.
    pub hover: f64,
    pub reward: CableReward,
}

impl Default for CableParams {
    fn default() -> Self {
        Self {
            wrist_yaw: false,
            start: Start::Loose,
            goal: Goal::Straight,
            keypoints: 10,
            cable: CableSpec::default(),
            ranges: CableRanges::default(),
            offset: 0.02,
            success_threshold: 0.8,
            hover: 0.015,
            reward: CableReward::default(),
        }
    }
}

/// The cable task's configuration.
pub type CableConfig = TaskConfig<CableParams>;
/// One cable world.
pub type CableEnv = TaskEnv<CableTask>;

/// Control steps the scripted straightening needs: the slowest success of 100 seeded
/// episodes (paper-9, seeds 1000 to 1099: 193 on average, 562 at most; docs/cable.md).
/// The default time limit is 1.5 times it.
pub const SCRIPTED_STEPS: f64 = 562.0;

/// How far the wrist may carry the palm from home: x and y, m each way (a straight cable
/// is 0.18 to 0.22 m long: the hand must reach both its ends wherever it lies); z down and
/// up, m (as for the cloth: fully retracted fingertips touch the table 35 mm down).
pub const CABLE_WRIST_XY: f64 = 0.12;
pub const CABLE_WRIST_DOWN: f64 = 0.035;
pub const CABLE_WRIST_UP: f64 = 0.06;

/// What one step reports besides observation, reward and `is_success`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CableInfo {
    /// Some fingertip pair holds the cable between them (a pinch that can lift).
    pub pinched: bool,
    /// No fingertip holds any particle.
    pub released: bool,
    /// 1 at the goal, 0 at the start.
    pub normalized_performance: f64,
    /// Distance between the cable's ends, m.
    pub end_to_end: f64,
    /// How far from the goal, m: `L - e` for `straight`, the mean particle distance to the
    /// goal curve for `shape`.
    pub goal_error: f64,
    /// Particles held by the fingertips.
    pub held: f64,
    /// Largest stretch of a link between neighbours (relative).
    pub max_stretch: f64,
    /// Places where the cable crosses itself seen from above.
    pub crossings: f64,
}

impl TaskInfo for CableInfo {
    const FLAGS: &'static [&'static str] = &["pinched", "released"];
    const VALUES: &'static [&'static str] = &[
        "normalized_performance",
        "end_to_end",
        "goal_error",
        "held",
        "max_stretch",
        "crossings",
    ];
    fn flag(&self, k: usize) -> bool {
        [self.pinched, self.released][k]
    }
    fn value(&self, k: usize) -> f64 {
        [
            self.normalized_performance,
            self.end_to_end,
            self.goal_error,
            self.held,
            self.max_stretch,
            self.crossings,
        ][k]
    }
}

/// The cable task's state: the episode's reference and goal.
#[derive(Serialize, Deserialize)]
pub struct CableTask {
    palm_home: Isometry3<f64>,
    /// The goal curve's particles (`shape`), m.
    goal: Vec<V>,
    /// Goal error at the reset, m.
    p0: f64,
    last_norm: f64,
}

/// The problems of the per-episode ranges.
fn check_ranges(r: &CableRanges, p: &mut Vec<Problem>) {
    check_range(p, "ranges.length", r.length, 0.1, 0.25);
    check_range(p, "ranges.linear_density", r.linear_density, 0.001, 1.0);
    check_range(
        p,
        "ranges.stretch_compliance",
        r.stretch_compliance,
        0.0,
        1e-3,
    );
    check_range(p, "ranges.bend_compliance", r.bend_compliance, 0.0, 100.0);
    check_range(p, "ranges.table_friction", r.table_friction, 0.0, 5.0);
    check_range(p, "ranges.tip_friction", r.tip_friction, 0.0, 5.0);
    if !(r.kinetic_ratio.is_finite() && r.kinetic_ratio > 0.0 && r.kinetic_ratio <= 1.0) {
        p.push(Problem::new(
            "ranges.kinetic_ratio",
            format!("must be in (0, 1], got {}", r.kinetic_ratio),
        ));
    }
}

/// The problems of the cable's fixed parameters (its spacing against the longest cable
/// of `r`).
fn check_cable(c: &CableSpec, r: &CableRanges, p: &mut Vec<Problem>) {
    if !(20..=100).contains(&c.n) {
        p.push(Problem::new(
            "cable.n",
            format!("particles must be 20 to 100, got {}", c.n),
        ));
    }
    if !(c.radius.is_finite() && c.radius >= 0.001 && c.radius <= 0.006) {
        p.push(Problem::new(
            "cable.radius",
            format!("must be 0.001 to 0.006 m, got {}", c.radius),
        ));
    } else if c.n >= 2 && r.length[1] / (c.n - 1) as f64 >= 2.0 * c.radius {
        p.push(Problem::new(
            "cable.n",
            format!(
                "the spacing of the longest cable ({:.4} m) must be under its diameter \
                 ({:.4} m), or strands pass between particles: use more particles",
                r.length[1] / (c.n - 1) as f64,
                2.0 * c.radius
            ),
        ));
    }
    for (name, v) in [
        ("cable.substep", c.substep),
        ("cable.pinch_force", c.pinch_force),
    ] {
        check_positive(p, name, v);
    }
    if !(c.substep <= 0.01 && c.iterations >= 1 && c.iterations <= 20) {
        p.push(Problem::new(
            "cable.substep",
            format!(
                "need substep <= 0.01 s and 1 to 20 iterations, got {} s and {}",
                c.substep, c.iterations
            ),
        ));
    }
    if !(c.pinch_reach.is_finite() && c.pinch_reach >= 0.0 && c.pinch_reach < 0.01) {
        p.push(Problem::new(
            "cable.pinch_reach",
            format!("must be in [0, 0.01) m, got {}", c.pinch_reach),
        ));
    }
    if !(c.damping.is_finite() && c.damping >= 0.0) {
        p.push(Problem::new(
            "cable.damping",
            format!("must be finite and >= 0, got {}", c.damping),
        ));
    }
    let [fs, fk] = c.self_friction;
    if !(fs.is_finite() && fk.is_finite() && fk >= 0.0 && fk <= fs && fs <= 5.0) {
        p.push(Problem::new(
            "cable.self_friction",
            format!(
                "need [static, kinetic] with 0 <= kinetic <= static <= 5, got {:?}",
                c.self_friction
            ),
        ));
    }
}

impl Task for CableTask {
    type Params = CableParams;
    type Info = CableInfo;
    const NAME: &'static str = "cable";
    const ID: &'static str = "DeltaHands/CableArrange-v0";

    fn check_state(&self, d: &Self) -> std::result::Result<(), String> {
        if d.goal.len() != self.goal.len() || d.goal.iter().any(|x| x.norm() > 10.0) {
            return Err("its goal curve is not this cable's".into());
        }
        Ok(())
    }

    fn check(cfg: &CableConfig, p: &mut Vec<Problem>) {
        let t = &cfg.task;
        check_ranges(&t.ranges, p);
        check_cable(&t.cable, &t.ranges, p);
        if !(t.offset.is_finite() && (0.0..=0.05).contains(&t.offset)) {
            p.push(Problem::new(
                "offset",
                format!("must be 0 to 0.05 m, got {}", t.offset),
            ));
        }
        if !(t.hover.is_finite() && t.hover > 0.0 && t.hover < 0.05) {
            p.push(Problem::new(
                "hover",
                format!("must be in (0, 0.05) m, got {}", t.hover),
            ));
        }
        if t.keypoints < 2 || t.keypoints > t.cable.n {
            p.push(Problem::new(
                "keypoints",
                format!(
                    "must be 2 to the particles ({}), got {}",
                    t.cable.n, t.keypoints
                ),
            ));
        }
        if !(t.success_threshold > 0.0 && t.success_threshold <= 1.0) {
            p.push(Problem::new(
                "success_threshold",
                format!("must be in (0, 1], got {}", t.success_threshold),
            ));
        }
        check_fingers(p, &cfg.hand, "cable", 2, " (a pinch is two fingertips)");
    }

    fn wrist(cfg: &CableConfig) -> Wrist {
        Wrist::On {
            yaw: cfg.task.wrist_yaw,
            low: [-CABLE_WRIST_XY, -CABLE_WRIST_XY, -CABLE_WRIST_DOWN],
            high: [CABLE_WRIST_XY, CABLE_WRIST_XY, CABLE_WRIST_UP],
        }
    }

    fn default_time_limit(_cfg: &CableConfig) -> usize {
        (1.5 * SCRIPTED_STEPS).ceil() as usize
    }

    fn terms(cfg: &CableConfig) -> Vec<Term> {
        let t = &cfg.task;
        let mut v = vec![Term::public("cable_keypoints", 3 * t.keypoints)];
        if t.goal == Goal::Shape {
            v.push(Term::public("goal_keypoints", 3 * t.keypoints));
        }
        v.push(Term::privileged("held_particles", cfg.hand.num_fingers()));
        v.push(Term::privileged("cable_particles", 3 * t.cable.n));
        v
    }

    fn build(cfg: &CableConfig) -> Result<(World, CableTask)> {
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
        let spec = t.cable;
        world.set_cable(Some(Cable::straight(
            spec,
            Vector3::new(0.0, 0.0, spec.radius),
            0.0,
        )));
        Ok((
            world,
            CableTask {
                palm_home,
                goal: Vec::new(),
                p0: 1.0,
                last_norm: 0.0,
            },
        ))
    }

    fn reset(&mut self, cx: &mut Cx<CableParams>, rng: &mut Pcg64) {
        let cfg = cx.cfg.clone();
        let t = &cfg.task;
        let spec = t.ranges.sample(t.cable, rng);
        let pts = shapes::draw(t.start, spec.n, spec.spacing(), spec.radius, t.offset, rng);
        self.goal = match t.goal {
            Goal::Straight => Vec::new(),
            Goal::Shape => shapes::draw(
                Start::Loose,
                spec.n,
                spec.spacing(),
                spec.radius,
                t.offset,
                rng,
            )
            .iter()
            .map(|p| p.cast::<f32>())
            .collect(),
        };
        cx.world.set_cable(Some(Cable::new(spec, &pts)));
        cx.driver.place_palm(&mut cx.world, self.palm_home);
        // Fingers spread at mid stroke, hovering over the table.
        let z = grasp_height(&cfg.hand);
        let open = actuators_for_tips(&cfg.hand, &ring(&cfg.hand, 0.035, z));
        cx.world.place_actuators(&open);
        cx.world.steps(2);
        self.p0 = self.goal_error(cx).max(1e-9);
        self.last_norm = self.normalized(cx);
    }

    fn score(&mut self, cx: &Cx<CableParams>) -> Score<CableInfo> {
        let t = &cx.cfg.task;
        let rw = t.reward;
        let c = cable(&cx.world);
        let norm = self.normalized(cx);
        let held = c.attachments().len();
        let mut r = rw.progress * (norm - self.last_norm);
        self.last_norm = norm;
        if held == 0 {
            r -= rw.reach * reach_gap(&cx.world);
        }
        let mut out = Score::<CableInfo>::default();
        out.info.normalized_performance = norm;
        out.info.end_to_end = c.end_to_end();
        out.info.goal_error = self.goal_error(cx);
        out.info.held = held as f64;
        out.info.pinched = c.pinched_by_pair();
        out.info.released = held == 0;
        out.info.max_stretch = c.stretch().0;
        out.info.crossings = c.crossings() as f64;
        if norm >= t.success_threshold && held == 0 {
            r += rw.success;
            out.success = true;
            out.terminated = true;
        }
        out.reward = r;
        out
    }

    fn observe(&self, cx: &Cx<CableParams>, part: Part, w: &mut ObsWriter) {
        let c = cable(&cx.world);
        let t = &cx.cfg.task;
        match part {
            Part::Public => {
                w.term("cable_keypoints");
                let x = c.positions();
                for i in keypoint_indices(x.len(), t.keypoints) {
                    w.put_all(x[i].iter().map(|v| *v as f64));
                }
                if t.goal == Goal::Shape {
                    w.term("goal_keypoints");
                    for i in keypoint_indices(self.goal.len(), t.keypoints) {
                        w.put_all(self.goal[i].iter().map(|v| *v as f64));
                    }
                }
            }
            Part::Privileged => {
                w.term("held_particles");
                for &h in &c.held_counts()[..cx.cfg.hand.num_fingers()] {
                    w.put(h as f64);
                }
                w.term("cable_particles");
                for p in c.positions() {
                    w.put_all(p.iter().map(|v| *v as f64));
                }
            }
        }
    }

    fn state(&self, cx: &Cx<CableParams>) -> Vec<(&'static str, Value)> {
        let w = &cx.world;
        let c = cable(w);
        let rows = |x: &[V]| {
            Value::Rows(
                x.iter()
                    .map(|p| p.iter().map(|v| *v as f64).collect())
                    .collect(),
            )
        };
        vec![
            ("particles", rows(c.positions())),
            ("goal", rows(&self.goal)),
            ("length", Value::Float(c.spec.length)),
            ("radius", Value::Float(c.spec.radius)),
            ("normalized_performance", Value::Float(self.normalized(cx))),
            (
                "held",
                Value::Ints(
                    c.held_counts()[..w.hand().num_fingers()]
                        .iter()
                        .map(|&h| h as i64)
                        .collect(),
                ),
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

    /// The goal curve (the world draws the cable).
    fn draw(&self, _cx: &Cx<CableParams>) -> Vec<Drawable> {
        let mut v = Vec::new();
        if !self.goal.is_empty() {
            v.push(Drawable::Points {
                key: "cable_goal",
                shape: vec![self.goal.len(), 3],
                points: crate::cable::flat_points(&self.goal),
                radius: None,
            });
        }
        v
    }

    /// The default cable straight on the table, the fingertips pressing on it (the cable
    /// task while dragging).
    fn ceiling_world(hand: &Hand) -> Result<World> {
        let scene = SceneSpec {
            table: Some(Default::default()),
            objects: Vec::new(),
            thread: None,
        };
        let mut w = World::new(hand.clone(), &scene, Default::default())?;
        let r = hand.spec().tip.radius;
        w.place_palm(palm_down_at(hand, [0.0, 0.0], r - 0.0003));
        let spec = CableSpec::default();
        w.set_cable(Some(Cable::straight(
            spec,
            Vector3::new(0.0, 0.0, spec.radius),
            0.0,
        )));
        let z = grasp_height(hand);
        w.place_actuators(&actuators_for_tips(hand, &ring(hand, 0.035, z)));
        w.steps((0.5 / w.params().schedule.dt) as usize);
        Ok(w)
    }
}

fn cable(w: &World) -> &Cable {
    w.cable().expect("the cable task has a cable")
}

/// `k` particle indices spread evenly along `n`, both ends included.
pub fn keypoint_indices(n: usize, k: usize) -> impl Iterator<Item = usize> {
    (0..k).map(move |i| ((i * (n - 1)) as f64 / (k - 1).max(1) as f64).round() as usize)
}

/// Distance from the nearer end of the cable to its nearest fingertip, m.
fn reach_gap(w: &World) -> f64 {
    let x = cable(w).positions();
    let n = w.hand().num_fingers();
    [x[0], x[x.len() - 1]]
        .iter()
        .map(|e| {
            let e = e.cast::<f64>();
            (0..n)
                .map(|k| (w.tip_position(k) - e).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Mean distance of the particles to the goal's, the nearer of the two pairings, m.
pub fn shape_error(x: &[V], goal: &[V]) -> f64 {
    let n = x.len().min(goal.len());
    let (mut a, mut b) = (0.0, 0.0);
    for i in 0..n {
        a += (x[i] - goal[i]).norm() as f64;
        b += (x[i] - goal[n - 1 - i]).norm() as f64;
    }
    a.min(b) / n.max(1) as f64
}

impl CableTask {
    /// How far from the goal, m (see [`CableInfo::goal_error`]).
    fn goal_error(&self, cx: &Cx<CableParams>) -> f64 {
        let c = cable(&cx.world);
        match cx.cfg.task.goal {
            Goal::Straight => (c.spec.length - c.end_to_end()).max(0.0),
            Goal::Shape => shape_error(c.positions(), &self.goal),
        }
    }

    /// `(p - p0) / (0 - p0)` with `p` the goal error: for `straight` this is SoftGym's
    /// `(e - e0) / (L - e0)`.
    pub fn normalized(&self, cx: &Cx<CableParams>) -> f64 {
        (self.goal_error(cx) - self.p0) / (0.0 - self.p0)
    }
}

/// The palm pose at home for a config (over the start region's centre).
pub fn palm_home(cfg: &CableConfig) -> Isometry3<f64> {
    palm_down_at(&cfg.hand, [0.0, 0.0], cfg.task.hover)
}

/// A drawn start shape, for tests and docs: the particles of seed `seed`'s episode
/// cable (length etc. from `ranges`), without a world.
pub fn sample_start(params: &CableParams, rng: &mut impl Rng) -> (CableSpec, Vec<Vector3<f64>>) {
    let spec = params.ranges.sample(params.cable, rng);
    let pts = shapes::draw(
        params.start,
        spec.n,
        spec.spacing(),
        spec.radius,
        params.offset,
        rng,
    );
    (spec, pts)
}

//! In-hand cube repositioning (`DeltaHands/CubeReposition-v0`).
//!
//! A cube held by the fingers at the start of each episode is to be moved to a goal
//! position and yaw. Goals are drawn the same way for every hand.

use deltahands_core::{Error, Hand, Problem, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::grasp::{actuators_for_tips, grasp_height, ring};
use crate::scenes::{cube_on_table, cube_world, pinch_and_lift, CubeSpec, SQUEEZE};
use crate::tasks::driver::yaw_of;
use crate::tasks::{
    check_fingers, Cx, Drawable, ObsWriter, Part, Score, Task, TaskConfig, TaskEnv, TaskInfo, Term,
    Value, Wrist,
};
use crate::world::{rpy_rotation, World};

/// Where an episode starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Start {
    /// The cube held by the fingers 20 mm above the table (default).
    Hand,
    /// The cube on the table between the open fingers.
    Table,
}

/// Reward coefficients (see the env docstring).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CubeReward {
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
}

impl Default for CubeReward {
    fn default() -> Self {
        Self {
            position: 1.0,
            yaw: 1.0,
            within: 1.0,
            success: 10.0,
            drop: 10.0,
        }
    }
}

/// The cube task's own parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CubeParams {
    /// The wrist moves the palm too: x, y, z velocity (up to 0.1 m/s) and yaw rate (up to
    /// 1 rad/s), four more action values; the palm stays within 5 cm of home per axis.
    pub wrist: bool,
    /// Where an episode starts: `hand` (pinched) or `table`.
    pub start: Start,
    /// Cube edge range, m.
    pub size: [f64; 2],
    /// Cube mass range, kg.
    pub mass: [f64; 2],
    /// Cube friction coefficient range.
    pub friction: [f64; 2],
    /// Goal offset from the start: disc radius, m.
    pub goal_radius: f64,
    /// Goal height half-range, m.
    pub goal_height: f64,
    /// Goal yaw half-range, rad.
    pub goal_yaw: f64,
    /// A goal is at least this far from the start in position (m) or in yaw (rad).
    pub goal_min_position: f64,
    pub goal_min_yaw: f64,
    /// Success thresholds: position error, m.
    pub success_position: f64,
    /// Success thresholds: yaw error, rad.
    pub success_yaw: f64,
    /// Steps the thresholds must hold for success.
    pub hold_steps: usize,
    pub reward: CubeReward,
}

impl Default for CubeParams {
    fn default() -> Self {
        Self {
            wrist: false,
            start: Start::Hand,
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
            reward: CubeReward::default(),
        }
    }
}

/// The cube task's configuration.
pub type CubeConfig = TaskConfig<CubeParams>;
/// One cube world.
pub type CubeEnv = TaskEnv<CubeTask>;

/// Height of the held cube's centre above its resting height, m.
pub const LIFT: f64 = 0.02;
/// The default time limit, env steps (5 s at 20 Hz).
pub const TIME_LIMIT: usize = 100;

/// What one step reports besides observation, reward and `is_success`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CubeInfo {
    pub dropped: bool,
    /// Position error to the goal, m.
    pub goal_distance: f64,
    /// Yaw error to the goal, rad (modulo the cube's quarter-turn symmetry).
    pub yaw_error: f64,
}

impl TaskInfo for CubeInfo {
    const FLAGS: &'static [&'static str] = &["dropped"];
    const VALUES: &'static [&'static str] = &["goal_distance", "yaw_error"];
    fn flag(&self, _k: usize) -> bool {
        self.dropped
    }
    fn value(&self, k: usize) -> f64 {
        [self.goal_distance, self.yaw_error][k]
    }
}

/// The cube task's state: the episode's goal and the cube.
#[derive(Serialize, Deserialize)]
pub struct CubeTask {
    goal_pos: Vector3<f64>,
    goal_yaw: f64,
    start_pos: Vector3<f64>,
    cube_half: f64,
    held: usize,
    palm_home: Isometry3<f64>,
}

/// Wrap an angle to the cube's quarter-turn symmetry, in [-pi/4, pi/4).
fn wrap_quarter(a: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    (a + 0.5 * q).rem_euclid(q) - 0.5 * q
}

impl Task for CubeTask {
    type Params = CubeParams;
    type Info = CubeInfo;
    const NAME: &'static str = "cube";
    const ID: &'static str = "DeltaHands/CubeReposition-v0";

    fn check_state(&self, d: &Self) -> std::result::Result<(), String> {
        let within = |v: &Vector3<f64>| v.norm() <= 10.0;
        if !(d.cube_half > 0.0 && d.cube_half <= 0.1 && within(&d.goal_pos) && within(&d.start_pos))
        {
            return Err("its cube or goal is out of bounds".into());
        }
        Ok(())
    }

    fn check(cfg: &CubeConfig, p: &mut Vec<Problem>) {
        let t = &cfg.task;
        let range = |p: &mut Vec<Problem>, name: &str, r: [f64; 2], lo: f64| {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] > lo && r[0] <= r[1]) {
                p.push(Problem::new(
                    name,
                    format!("need finite {lo} < low <= high, got {r:?}"),
                ));
            }
        };
        range(p, "size", t.size, 0.0);
        range(p, "mass", t.mass, 0.0);
        range(p, "friction", t.friction, -1e-12);
        check_fingers(p, &cfg.hand, "cube", 2, "");
    }

    fn wrist(cfg: &CubeConfig) -> Wrist {
        Wrist::optional(cfg.task.wrist)
    }

    fn default_time_limit(_cfg: &CubeConfig) -> usize {
        TIME_LIMIT
    }

    fn terms(_cfg: &CubeConfig) -> Vec<Term> {
        vec![
            Term::public("goal", 5),
            Term::privileged("cube_pose", 7),
            Term::privileged("cube_velocity", 6),
            Term::privileged("goal_error", 4),
        ]
    }

    fn build(cfg: &CubeConfig) -> Result<(World, CubeTask)> {
        let t = &cfg.task;
        let half = 0.25 * (t.size[0] + t.size[1]);
        let scene = cube_on_table(CubeSpec {
            size: 2.0 * half,
            mass: 0.5 * (t.mass[0] + t.mass[1]),
            friction: 0.5 * (t.friction[0] + t.friction[1]),
        });
        let mut world = World::new(cfg.hand.clone(), &scene, cfg.common.physics)?;
        let lift = if t.start == Start::Hand { LIFT } else { 0.0 };
        let palm_home = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, half + lift + grasp_height(&cfg.hand)),
            rpy_rotation([std::f64::consts::PI, 0.0, 0.0]),
        );
        world.place_palm(palm_home);
        if t.start == Start::Hand {
            start_grasp_holds(cfg, &scene, palm_home)?;
        }
        Ok((
            world,
            CubeTask {
                goal_pos: Vector3::zeros(),
                goal_yaw: 0.0,
                start_pos: Vector3::zeros(),
                cube_half: half,
                held: 0,
                palm_home,
            },
        ))
    }

    fn reset(&mut self, cx: &mut Cx<CubeParams>, rng: &mut Pcg64) {
        let cfg = cx.cfg.clone();
        let t = &cfg.task;
        let size = rng.random_range(t.size[0]..=t.size[1]);
        let mass = rng.random_range(t.mass[0]..=t.mass[1]);
        let friction = rng.random_range(t.friction[0]..=t.friction[1]);
        let half = 0.5 * size;
        self.cube_half = half;
        cx.world
            .set_object_box(0, Vector3::repeat(half), mass, friction);
        let jitter_xy = Vector3::new(
            rng.random_range(-0.001..=0.001),
            rng.random_range(-0.001..=0.001),
            0.0,
        );
        let yaw = std::f64::consts::FRAC_PI_4 + rng.random_range(-0.05..=0.05);
        let r = cfg.hand.spec().tip.radius;
        let z = grasp_height(&cfg.hand);
        let palm_z = self.palm_home.translation.z;
        let centre_z = palm_z - z;
        let cube = Isometry3::from_parts(
            Translation3::from(Vector3::new(0.0, 0.0, centre_z) + jitter_xy),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        cx.driver.place_palm(&mut cx.world, self.palm_home);
        match t.start {
            Start::Hand => place_in_grasp(&mut cx.world, &cfg.hand, self.palm_home, cube, half),
            Start::Table => {
                let on_table = Isometry3::from_parts(
                    Translation3::new(jitter_xy.x, jitter_xy.y, half),
                    cube.rotation,
                );
                cx.world.place_object(0, on_table);
                let open = actuators_for_tips(
                    &cfg.hand,
                    &ring(&cfg.hand, half + r + crate::scenes::OPEN_GAP, z),
                );
                cx.world.place_actuators(&open);
            }
        }
        // Two physics steps let the loaded grasp settle before the episode starts.
        cx.world.steps(2);
        let start = cx.world.object_pose(0);
        self.start_pos = start.translation.vector;
        let start_yaw = yaw_of(&start.rotation);
        loop {
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let rr = t.goal_radius * rng.random_range(0.0f64..=1.0).sqrt();
            let dz = rng.random_range(-t.goal_height..=t.goal_height);
            let dyaw = rng.random_range(-t.goal_yaw..=t.goal_yaw);
            let d = Vector3::new(rr * a.cos(), rr * a.sin(), dz);
            if d.norm() >= t.goal_min_position || dyaw.abs() >= t.goal_min_yaw {
                self.goal_pos = self.start_pos + d;
                self.goal_yaw = start_yaw + dyaw;
                break;
            }
        }
        self.held = 0;
    }

    fn score(&mut self, cx: &Cx<CubeParams>) -> Score<CubeInfo> {
        let t = &cx.cfg.task;
        let (e, yaw) = self.errors(&cx.world);
        let d = e.norm();
        let mut out = Score::<CubeInfo>::default();
        out.info.goal_distance = d;
        out.info.yaw_error = yaw.abs();
        let within = d < t.success_position && yaw.abs() < t.success_yaw;
        self.held = if within { self.held + 1 } else { 0 };
        let dropped = dropped(&self.start_pos, &cx.world.object_pose(0).translation.vector);
        let rw = t.reward;
        // Positive shaping (in the style of IsaacGymEnvs' 1 / (d_rot + 0.1)): each error
        // term gives up to 1 per step, so ending an episode early by dropping the cube
        // never pays, and since success does not end the episode, staying at the goal does.
        let mut r = rw.position / (1.0 + d / 0.01) + rw.yaw / (1.0 + yaw.abs() / 0.1);
        if within {
            r += rw.within;
        }
        // Success does not end the episode: the policy is rewarded for holding the cube at
        // the goal until the time limit, and `is_success` reports whether it is held there.
        if self.held >= t.hold_steps {
            if self.held == t.hold_steps {
                r += rw.success;
            }
            out.success = true;
        }
        if dropped {
            r -= rw.drop;
            out.info.dropped = true;
            out.terminated = true;
        }
        out.reward = r;
        out
    }

    fn observe(&self, cx: &Cx<CubeParams>, part: Part, w: &mut ObsWriter) {
        match part {
            Part::Public => {
                w.term("goal");
                w.put_all(self.goal_pos.iter().copied());
                w.put(self.goal_yaw.cos());
                w.put(self.goal_yaw.sin());
            }
            Part::Privileged => {
                let p = cx.world.object_pose(0);
                w.term("cube_pose");
                w.put_all(p.translation.vector.iter().copied());
                let q = p.rotation.quaternion();
                w.put_all([q.w, q.i, q.j, q.k]);
                w.term("cube_velocity");
                let (lv, av) = cx.world.object_velocity(0);
                w.put_all(lv.iter().chain(av.iter()).copied());
                w.term("goal_error");
                let (e, yaw) = self.errors(&cx.world);
                w.put_all(e.iter().copied());
                w.put(yaw);
            }
        }
    }

    fn state(&self, cx: &Cx<CubeParams>) -> Vec<(&'static str, Value)> {
        vec![
            ("goal", Value::Floats(self.goal_pos.as_slice().to_vec())),
            ("goal_yaw", Value::Float(self.goal_yaw)),
            ("cube_half", Value::Float(self.cube_half)),
            (
                "palm",
                Value::Floats(cx.world.palm_pose().translation.vector.as_slice().to_vec()),
            ),
        ]
    }

    fn draw(&self, cx: &Cx<CubeParams>) -> Vec<Drawable> {
        let h = self.cube_half;
        let goal = Isometry3::from_parts(
            Translation3::from(self.goal_pos),
            UnitQuaternion::from_euler_angles(0.0, 0.0, self.goal_yaw),
        );
        vec![
            Drawable::Box {
                pose: cx.world.object_pose(0),
                half: [h; 3],
                colour: [200, 60, 50],
                wire: false,
            },
            Drawable::Box {
                pose: goal,
                half: [h; 3],
                colour: [20, 170, 60],
                wire: true,
            },
        ]
    }

    /// The hand pinching the cube lifted 1 cm off the table (as the `cube` criterion bench).
    fn ceiling_world(hand: &Hand) -> Result<World> {
        let mut w = cube_world(hand.clone(), CubeSpec::default(), Default::default())?;
        pinch_and_lift(&mut w, CubeSpec::default(), 0.01);
        Ok(w)
    }
}

/// The cube counts as dropped 15 mm below or 30 mm sideways of where it started (m).
fn dropped(start: &Vector3<f64>, p: &Vector3<f64>) -> bool {
    p.z < start.z - 0.015 || (p.xy() - start.xy()).norm() > 0.03
}

/// The cube at `cube` (world) between the fingertips, which press `SQUEEZE` into its faces
/// on a ring around it.
fn place_in_grasp(
    world: &mut World,
    hand: &Hand,
    palm: Isometry3<f64>,
    cube: Isometry3<f64>,
    half: f64,
) {
    let r = hand.spec().tip.radius;
    let z = grasp_height(hand);
    world.place_object(0, cube);
    let touch: Vec<Vector3<f64>> = ring(hand, half + r, z)
        .iter()
        .map(|t| (palm * nalgebra::Point3::from(*t)).coords)
        .collect();
    let pinch = actuators_for_tips(hand, &ring(hand, half + r - SQUEEZE, z));
    world.place_grasp(&pinch, &touch);
}

/// Seconds the start grasp must hold the cube, with the actuators still, at construction.
const START_HOLD: f64 = 0.5;

/// With `start="hand"` every episode begins with the cube pinched on a ring of fingertips;
/// a hand whose fingers cannot hold it there (too few around the cube, or too far apart
/// or out of reach of the ring) would end every episode at its first step. Refuse such a
/// hand up front: build the start on a world of its own and check that it stays held for
/// `START_HOLD` s, for the hardest cubes the episodes draw: the heaviest and most slippery,
/// at the smallest and the largest size (a hand can reach round the middle cube and still
/// drop the others; the design-space tests found 3% of random hands that did).
fn start_grasp_holds(
    cfg: &CubeConfig,
    scene: &crate::scene::SceneSpec,
    palm: Isometry3<f64>,
) -> Result<()> {
    let t = &cfg.task;
    for size in t.size {
        let half = 0.5 * size;
        let mut w = World::new(cfg.hand.clone(), scene, cfg.common.physics)?;
        w.set_object_box(0, Vector3::repeat(half), t.mass[1], t.friction[0]);
        w.place_palm(palm);
        let cube = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, palm.translation.z - grasp_height(&cfg.hand)),
            UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4),
        );
        place_in_grasp(&mut w, &cfg.hand, palm, cube, half);
        w.steps(2);
        let start = w.object_pose(0).translation.vector;
        let n = (START_HOLD / cfg.common.physics.schedule.dt).round() as usize;
        w.steps(n);
        let p = w.object_pose(0).translation.vector;
        if w.physics_error().is_none() && !dropped(&start, &p) {
            continue;
        }
        return Err(Error::Config(vec![Problem::new(
            "hand",
            format!(
                "this hand does not hold the cube in the task's start grasp (a {:.0} mm, {:.0} g \
                 cube with friction {:.2} fell {:.0} mm and moved {:.0} mm sideways in \
                 {START_HOLD} s): start=\"hand\" pinches the cube on a ring of fingertips, \
                 which needs fingers around it (no gap of more than half a turn between \
                 neighbours) that reach the ring; use start=\"table\", or spread the fingers",
                size * 1e3,
                t.mass[1] * 1e3,
                t.friction[0],
                (start.z - p.z).max(0.0) * 1e3,
                (p.xy() - start.xy()).norm() * 1e3
            ),
        )]));
    }
    Ok(())
}

impl CubeTask {
    pub fn goal(&self) -> (Vector3<f64>, f64) {
        (self.goal_pos, self.goal_yaw)
    }
    pub fn cube_half(&self) -> f64 {
        self.cube_half
    }

    fn errors(&self, world: &World) -> (Vector3<f64>, f64) {
        let p = world.object_pose(0);
        let e = self.goal_pos - p.translation.vector;
        let yaw = wrap_quarter(self.goal_yaw - yaw_of(&p.rotation));
        (e, yaw)
    }
}

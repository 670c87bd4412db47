//! The batched task environments. Python validates and converts actions; this layer
//! copies them in with the GIL held, steps with it released, and copies results out
//! into fresh arrays (never written again once returned). One Python class serves every
//! task; the task's own parts (info keys, render and task state) are dispatched here.

use std::sync::Mutex;

use deltahands_sim::batch::{BatchEnv, BatchStep};
use deltahands_sim::control::{ActionMode, Control};
use deltahands_sim::scenes::{BOTTLE, CAP};
use deltahands_sim::tasks::cap::{self, CapConfig, CapEnv};
use deltahands_sim::tasks::cloth::{self, ClothConfig, ClothEnv};
use deltahands_sim::tasks::cube::{self, CubeConfig, CubeEnv, Start};
use deltahands_sim::tasks::{Task, TaskInfo};
use deltahands_sim::World;
use numpy::{PyArrayDyn, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::out;
use crate::errors::{argument, IntoPyResult};
use crate::hand::PyHandSpec;

enum AnyBatch {
    Cube(BatchEnv<CubeEnv>),
    Cap(BatchEnv<CapEnv>),
    Cloth(BatchEnv<ClothEnv>),
}

/// Run `$body` with `$b` bound to the task's batch, whatever the task.
macro_rules! each {
    ($any:expr, $b:ident => $body:expr) => {
        match $any {
            AnyBatch::Cube($b) => $body,
            AnyBatch::Cap($b) => $body,
            AnyBatch::Cloth($b) => $body,
        }
    };
}

#[pyclass(module = "deltahands._native", name = "Batch", frozen)]
pub struct PyBatch {
    inner: Mutex<AnyBatch>,
    layout: Vec<(&'static str, usize, bool)>,
    flags: &'static [&'static str],
    values: &'static [&'static str],
    n: usize,
    obs_dim: usize,
    act_dim: usize,
}

fn info_dict<'py, I: TaskInfo>(py: Python<'py>, infos: &[I]) -> PyResult<Bound<'py, PyDict>> {
    let n = infos.len();
    let d = PyDict::new(py);
    for (k, name) in I::FLAGS.iter().enumerate() {
        d.set_item(
            name,
            out(py, &[n], &[], infos.iter().map(|i| i.flag(k)).collect()),
        )?;
    }
    for (k, name) in I::VALUES.iter().enumerate() {
        d.set_item(
            name,
            out(py, &[n], &[], infos.iter().map(|i| i.value(k)).collect()),
        )?;
    }
    Ok(d)
}

type StepArrays<'py> = (
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyArrayDyn<bool>>,
    Bound<'py, PyArrayDyn<bool>>,
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
);

fn step_arrays<'py, I: TaskInfo>(
    py: Python<'py>,
    n: usize,
    d: usize,
    s: BatchStep<I>,
) -> PyResult<StepArrays<'py>> {
    Ok((
        out(py, &[n, d], &[], s.obs),
        out(py, &[n], &[], s.reward),
        out(py, &[n], &[], s.terminated),
        out(py, &[n], &[], s.truncated),
        out(py, &[n, d], &[], s.final_obs),
        info_dict(py, &s.info)?,
        info_dict(py, &s.final_info)?,
    ))
}

fn pose(p: nalgebra::Isometry3<f64>) -> Vec<f64> {
    let q = p.rotation.quaternion();
    let t = p.translation.vector;
    vec![t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// The hand part of a render state: palm, links, tips.
fn hand_state<'py>(py: Python<'py>, w: &World) -> PyResult<Bound<'py, PyDict>> {
    let hand = w.hand();
    let n = hand.num_fingers();
    let d = PyDict::new(py);
    d.set_item("palm", pose(w.palm_pose()))?;
    d.set_item("palm_half", hand.spec().layout.radius + 0.02)?;
    let mut legs = Vec::with_capacity(n * 18);
    for k in 0..n {
        for leg in w.leg_points(k) {
            for p in leg {
                legs.extend_from_slice(p.as_slice());
            }
        }
    }
    d.set_item("legs", out(py, &[n, 3, 2, 3], &[], legs))?;
    let tips: Vec<f64> = (0..n)
        .flat_map(|k| w.tip_position(k).as_slice().to_vec())
        .collect();
    d.set_item("tips", out(py, &[n, 3], &[], tips))?;
    d.set_item("tip_radius", hand.spec().tip.radius)?;
    Ok(d)
}

/// A drawable body: `kind` box (half extents) or cylinder (radius, half height, along
/// body z), pose, RGB colour, and `wire` for outlines only.
fn body<'py>(
    py: Python<'py>,
    kind: &str,
    p: nalgebra::Isometry3<f64>,
    size: Vec<f64>,
    colour: [u8; 3],
    wire: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kind", kind)?;
    d.set_item("pose", pose(p))?;
    d.set_item("size", size)?;
    d.set_item("colour", colour.to_vec())?;
    d.set_item("wire", wire)?;
    Ok(d)
}

impl PyBatch {
    fn check_index(&self, i: usize) -> PyResult<()> {
        if i >= self.n {
            return Err(argument(
                "i",
                format!("allowed 0..={}, got {i}", self.n - 1),
            ));
        }
        Ok(())
    }

    fn wrap<E: Task>(
        b: BatchEnv<E>,
        layout: Vec<(&'static str, usize, bool)>,
        any: fn(BatchEnv<E>) -> AnyBatch,
    ) -> PyBatch {
        PyBatch {
            n: b.num_envs(),
            obs_dim: b.obs_dim(),
            act_dim: b.act_dim(),
            flags: <E::Info as TaskInfo>::FLAGS,
            values: <E::Info as TaskInfo>::VALUES,
            inner: Mutex::new(any(b)),
            layout,
        }
    }
}

fn parse_common(control: &str, action_mode: &str) -> PyResult<(Control, ActionMode)> {
    Ok((
        Control::parse(control).py()?,
        ActionMode::parse(action_mode).py()?,
    ))
}

/// The cube task's batch (`DeltaHands/CubeReposition-v0`).
#[pyfunction]
#[pyo3(signature = (hand, num_envs, num_threads, control="actuators", action_mode="absolute", wrist=false, privileged=true, start="hand", max_episode_steps=100))]
#[allow(clippy::too_many_arguments)]
fn cube_batch(
    hand: &PyHandSpec,
    num_envs: usize,
    num_threads: usize,
    control: &str,
    action_mode: &str,
    wrist: bool,
    privileged: bool,
    start: &str,
    max_episode_steps: usize,
) -> PyResult<PyBatch> {
    let mut cfg = CubeConfig::new(hand.hand.clone());
    (cfg.control, cfg.action_mode) = parse_common(control, action_mode)?;
    cfg.wrist = wrist;
    cfg.privileged = privileged;
    cfg.start = match start {
        "hand" => Start::Hand,
        "table" => Start::Table,
        _ => {
            return Err(argument(
                "start",
                format!("unknown start `{start}`; allowed: hand, table"),
            ))
        }
    };
    cfg.max_episode_steps = max_episode_steps;
    let layout = cube::observation_layout(&cfg);
    let b = BatchEnv::<CubeEnv>::new(cfg, num_envs, num_threads).py()?;
    Ok(PyBatch::wrap(b, layout, AnyBatch::Cube))
}

/// The cap task's batch (`DeltaHands/CapTwist-v0`).
#[pyfunction]
#[pyo3(signature = (hand, num_envs, num_threads, control="actuators", action_mode="absolute", wrist=false, privileged=true, target_turns=0.5, remove=false, free_bottle=false, max_episode_steps=None))]
#[allow(clippy::too_many_arguments)]
fn cap_batch(
    hand: &PyHandSpec,
    num_envs: usize,
    num_threads: usize,
    control: &str,
    action_mode: &str,
    wrist: bool,
    privileged: bool,
    target_turns: f64,
    remove: bool,
    free_bottle: bool,
    max_episode_steps: Option<usize>,
) -> PyResult<PyBatch> {
    let mut cfg = CapConfig::new(hand.hand.clone());
    (cfg.control, cfg.action_mode) = parse_common(control, action_mode)?;
    cfg.wrist = wrist;
    cfg.privileged = privileged;
    cfg.target_turns = target_turns;
    cfg.remove = remove;
    cfg.cap.free_bottle = free_bottle;
    cfg.max_episode_steps = max_episode_steps;
    let layout = cap::observation_layout(&cfg);
    let b = BatchEnv::<CapEnv>::new(cfg, num_envs, num_threads).py()?;
    Ok(PyBatch::wrap(b, layout, AnyBatch::Cap))
}

/// The cloth task's batch (`DeltaHands/ClothFold-v0`).
#[pyfunction]
#[pyo3(signature = (hand, num_envs, num_threads, control="actuators", action_mode="absolute", wrist_yaw=false, privileged=true, folds=1, particle_grid=0, max_episode_steps=None))]
#[allow(clippy::too_many_arguments)]
fn cloth_batch(
    hand: &PyHandSpec,
    num_envs: usize,
    num_threads: usize,
    control: &str,
    action_mode: &str,
    wrist_yaw: bool,
    privileged: bool,
    folds: usize,
    particle_grid: usize,
    max_episode_steps: Option<usize>,
) -> PyResult<PyBatch> {
    let mut cfg = ClothConfig::new(hand.hand.clone());
    (cfg.control, cfg.action_mode) = parse_common(control, action_mode)?;
    cfg.wrist_yaw = wrist_yaw;
    cfg.privileged = privileged;
    cfg.folds = folds;
    cfg.particle_grid = particle_grid;
    cfg.max_episode_steps = max_episode_steps;
    let layout = cloth::observation_layout(&cfg);
    let b = BatchEnv::<ClothEnv>::new(cfg, num_envs, num_threads).py()?;
    Ok(PyBatch::wrap(b, layout, AnyBatch::Cloth))
}

#[pymethods]
impl PyBatch {
    #[getter]
    fn num_envs(&self) -> usize {
        self.n
    }
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    #[getter]
    fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// Observation terms in order: (name, size, privileged).
    #[getter]
    fn observation_layout(&self) -> Vec<(String, usize, bool)> {
        self.layout
            .iter()
            .map(|(n, s, p)| (n.to_string(), *s, *p))
            .collect()
    }
    /// The info keys of a step, flags first.
    #[getter]
    fn info_keys(&self) -> Vec<&'static str> {
        self.flags.iter().chain(self.values).copied().collect()
    }
    /// Time limit of an episode in env steps.
    #[getter]
    fn max_episode_steps(&self) -> usize {
        match &*self.inner.lock().expect("env lock") {
            AnyBatch::Cube(b) => b.env(0).config().max_episode_steps,
            AnyBatch::Cap(b) => b.env(0).config().time_limit(),
            AnyBatch::Cloth(b) => b.env(0).config().time_limit(),
        }
    }

    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let obs =
            py.detach(|| each!(&mut *self.inner.lock().expect("env lock"), b => b.reset(seed)));
        Ok(out(py, &[self.n, self.obs_dim], &[], obs))
    }

    /// actions: float32 (num_envs, act_dim), finite, in [-1, 1] (checked by Python).
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<StepArrays<'py>> {
        if actions.shape() != [self.n, self.act_dim] {
            return Err(argument(
                "actions",
                format!(
                    "expected shape ({}, {}), got {:?}",
                    self.n,
                    self.act_dim,
                    actions.shape()
                ),
            ));
        }
        let a = actions
            .as_slice()
            .map_err(|_| argument("actions", "must be C-contiguous"))?
            .to_vec();
        let (n, d) = (self.n, self.obs_dim);
        enum Out {
            Cube(BatchStep<cube::StepInfo>),
            Cap(BatchStep<cap::CapInfo>),
            Cloth(BatchStep<cloth::ClothInfo>),
        }
        let s = py.detach(|| match &mut *self.inner.lock().expect("env lock") {
            AnyBatch::Cube(b) => Out::Cube(b.step(&a)),
            AnyBatch::Cap(b) => Out::Cap(b.step(&a)),
            AnyBatch::Cloth(b) => Out::Cloth(b.step(&a)),
        });
        match s {
            Out::Cube(s) => step_arrays(py, n, d, s),
            Out::Cap(s) => step_arrays(py, n, d, s),
            Out::Cloth(s) => step_arrays(py, n, d, s),
        }
    }

    /// Task state of env i for scripted policies, a dict. Cube: `goal` (m), `goal_yaw`
    /// (rad), `cube_half` (m), `palm` (m). Cap: `turns`, `lift` (m), `cap_radius` (m),
    /// `phase` (engaged, released, free), `static_torque` (N m), `palm` (m). Cloth:
    /// `grasp_points` (2, 3) (m), `side` (m), `normalized_performance`, `held` (per tip),
    /// `pinched`, `palm` (m), `palm_home` (m).
    fn task_state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.check_index(i)?;
        let d = PyDict::new(py);
        match &*self.inner.lock().expect("env lock") {
            AnyBatch::Cube(b) => {
                let e = b.env(i);
                let (g, y) = e.goal();
                d.set_item("goal", g.as_slice().to_vec())?;
                d.set_item("goal_yaw", y)?;
                d.set_item("cube_half", e.cube_half())?;
                d.set_item(
                    "palm",
                    e.world().palm_pose().translation.vector.as_slice().to_vec(),
                )?;
            }
            AnyBatch::Cap(b) => {
                let e = b.env(i);
                let w = e.world();
                let t = w.thread().expect("thread");
                d.set_item("turns", t.angle / std::f64::consts::TAU)?;
                d.set_item("lift", w.thread_lift())?;
                d.set_item("cap_radius", e.config().cap.radius)?;
                d.set_item("phase", format!("{:?}", t.phase).to_lowercase())?;
                d.set_item("static_torque", t.spec.static_torque)?;
                d.set_item("palm", w.palm_pose().translation.vector.as_slice().to_vec())?;
            }
            AnyBatch::Cloth(b) => {
                let e = b.env(i);
                let w = e.world();
                let c = e.cloth();
                let g: Vec<Vec<f64>> = e
                    .grasp_points()
                    .iter()
                    .map(|p| p.as_slice().to_vec())
                    .collect();
                d.set_item("grasp_points", g)?;
                d.set_item("side", c.spec.side)?;
                d.set_item("normalized_performance", e.normalized_performance())?;
                let mut held = vec![0usize; w.hand().num_fingers()];
                for a in c.attachments() {
                    held[a.tip] += 1;
                }
                d.set_item("held", held)?;
                d.set_item("pinched", c.pinched_by_pair())?;
                d.set_item("palm", w.palm_pose().translation.vector.as_slice().to_vec())?;
                d.set_item(
                    "palm_home",
                    cloth::palm_home(e.config())
                        .translation
                        .vector
                        .as_slice()
                        .to_vec(),
                )?;
            }
        }
        Ok(d)
    }

    /// What a renderer needs of env i, world frame, SI units: a dict with `palm` (position,
    /// quaternion w x y z), `palm_half` (m), `legs` (N, 3, 2, 3) carriage and platform
    /// points, `tips` (N, 3), `tip_radius`, and `bodies`, a list of drawable bodies (dicts
    /// with `kind` box or cylinder, `pose`, `size`, `colour`, `wire`), and for the cloth
    /// `cloth`, its particle positions (n, n, 3).
    fn render_state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.check_index(i)?;
        let g = self.inner.lock().expect("env lock");
        let w = each!(&*g, b => b.env(i).world());
        let d = hand_state(py, w)?;
        let mut bodies = Vec::new();
        match &*g {
            AnyBatch::Cube(b) => {
                let e = b.env(i);
                let h = e.cube_half();
                bodies.push(body(
                    py,
                    "box",
                    w.object_pose(0),
                    vec![h; 3],
                    [200, 60, 50],
                    false,
                )?);
                let (gp, gy) = e.goal();
                let goal = nalgebra::Isometry3::from_parts(
                    nalgebra::Translation3::from(gp),
                    nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, gy),
                );
                bodies.push(body(py, "box", goal, vec![h; 3], [20, 170, 60], true)?);
            }
            AnyBatch::Cap(b) => {
                let c = b.env(i).config().cap;
                let bp = w.object_pose(BOTTLE);
                let hb = 0.5 * c.bottle_height;
                bodies.push(body(
                    py,
                    "cylinder",
                    bp,
                    vec![c.bottle_radius, hb],
                    [70, 130, 190],
                    false,
                )?);
                let neck = bp * nalgebra::Translation3::new(0.0, 0.0, hb + 0.5 * c.neck_height);
                bodies.push(body(
                    py,
                    "cylinder",
                    neck,
                    vec![c.neck_radius, 0.5 * c.neck_height],
                    [70, 130, 190],
                    false,
                )?);
                bodies.push(body(
                    py,
                    "cylinder",
                    w.object_pose(CAP),
                    vec![c.radius, 0.5 * c.height],
                    [200, 60, 50],
                    false,
                )?);
            }
            AnyBatch::Cloth(b) => {
                let c = b.env(i).cloth();
                let n = c.spec.n;
                let x: Vec<f64> = c
                    .positions()
                    .iter()
                    .flat_map(|p| [p.x as f64, p.y as f64, p.z as f64])
                    .collect();
                d.set_item("cloth", out(py, &[n, n, 3], &[], x))?;
            }
        }
        d.set_item("bodies", bodies)?;
        Ok(d)
    }

    /// Make env i's next step fail (tests of physics-error handling).
    fn inject_fault(&self, i: usize) -> PyResult<()> {
        self.check_index(i)?;
        each!(&mut *self.inner.lock().expect("env lock"), b => b.env_mut(i).inject_fault());
        Ok(())
    }
}

/// The cap task's default time limit in env steps for a level (1.5 times what the
/// scripted gait needs).
#[pyfunction]
#[pyo3(signature = (target_turns=0.5, remove=false))]
fn cap_time_limit(target_turns: f64, remove: bool) -> usize {
    let mut cfg = CapConfig::new(deltahands_core::preset_hand("paper-9").expect("preset"));
    cfg.target_turns = target_turns;
    cfg.remove = remove;
    cfg.time_limit()
}

/// The cloth task's default time limit in env steps for a level (1.5 times what the
/// scripted fold needs per fold).
#[pyfunction]
#[pyo3(signature = (folds=1))]
fn cloth_time_limit(folds: usize) -> usize {
    let mut cfg = ClothConfig::new(deltahands_core::preset_hand("paper-9").expect("preset"));
    cfg.folds = folds;
    cfg.time_limit()
}

/// Physics-only ceiling of a task's schedule in env steps/s (see `deltahands.bench`);
/// `task` is `cube`, `cap` or `cloth`.
#[pyfunction]
#[pyo3(signature = (hand, num_worlds, num_threads, control_steps=200, task="cube"))]
fn physics_ceiling(
    py: Python<'_>,
    hand: &PyHandSpec,
    num_worlds: usize,
    num_threads: usize,
    control_steps: usize,
    task: &str,
) -> PyResult<f64> {
    use deltahands_sim::batch::CeilingScene;
    let scene = match task {
        "cube" => CeilingScene::Cube,
        "cap" => CeilingScene::Cap,
        "cloth" => CeilingScene::Cloth,
        _ => {
            return Err(argument(
                "task",
                format!("unknown task `{task}`; allowed: cube, cap, cloth"),
            ))
        }
    };
    let h = hand.hand.clone();
    let steps = (0.05 / deltahands_sim::Schedule::DEFAULT.dt).round() as usize;
    py.detach(|| {
        deltahands_sim::batch::physics_ceiling(
            h,
            scene,
            num_worlds,
            num_threads,
            steps,
            control_steps,
        )
    })
    .py()
}

/// Seconds per cloth substep of one default 20 x 20 cloth under resting fingertips, on one
/// thread: the cloth scene's physics with its cloth minus without (see `deltahands.bench`).
#[pyfunction]
#[pyo3(signature = (hand, num_worlds=16, control_steps=100))]
fn cloth_substep_cost(
    py: Python<'_>,
    hand: &PyHandSpec,
    num_worlds: usize,
    control_steps: usize,
) -> PyResult<f64> {
    let h = hand.hand.clone();
    let steps = (0.05 / deltahands_sim::Schedule::DEFAULT.dt).round() as usize;
    py.detach(|| {
        deltahands_sim::batch::cloth_substep_cost(h, num_worlds.max(1), steps, control_steps.max(1))
    })
    .py()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(cloth_substep_cost, m)?)?;
    m.add_class::<PyBatch>()?;
    m.add_function(wrap_pyfunction!(cube_batch, m)?)?;
    m.add_function(wrap_pyfunction!(cap_batch, m)?)?;
    m.add_function(wrap_pyfunction!(cap_time_limit, m)?)?;
    m.add_function(wrap_pyfunction!(cloth_batch, m)?)?;
    m.add_function(wrap_pyfunction!(cloth_time_limit, m)?)?;
    m.add_function(wrap_pyfunction!(physics_ceiling, m)?)?;
    Ok(())
}

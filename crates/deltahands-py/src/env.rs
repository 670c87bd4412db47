//! The batched task environments. Python validates and converts actions; this layer
//! copies them in with the GIL held, steps with it released, and copies results out
//! into fresh arrays (never written again once returned). One Python class serves every
//! task, through the task registry of `deltahands-sim`: nothing here names a task.

use std::sync::Mutex;

use deltahands_core::Error;
use deltahands_sim::batch::Autoreset;
use deltahands_sim::tasks::registry::{find, AnyBatch, StepColumns, TaskEntry, TASKS};
use deltahands_sim::tasks::Drawable;
use deltahands_sim::World;
use numpy::{PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use serde_json::Value as Json;

use crate::arrays::out;
use crate::errors::{argument, internal, panic_text, to_py, IntoPyResult};
use crate::hand::PyHandSpec;
use crate::values::{from_json, from_value, to_json};

/// The batch and, once a Rust panic has interrupted one of its calls, what happened:
/// its worlds may be half-stepped then, so every later call is refused.
struct Inner {
    batch: Box<dyn AnyBatch>,
    broken: Option<String>,
}

#[pyclass(module = "deltahands._native", name = "Batch", frozen)]
pub struct PyBatch {
    inner: Mutex<Inner>,
    task: &'static TaskEntry,
    layout: Vec<(String, usize, bool)>,
    flags: Vec<&'static str>,
    values: Vec<&'static str>,
    n: usize,
    obs_dim: usize,
    act_dim: usize,
}

type StepArrays<'py> = (
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyArrayDyn<bool>>,
    Bound<'py, PyArrayDyn<bool>>,
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    Bound<'py, PyArrayDyn<bool>>,
);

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
    let plate = deltahands_sim::world::palm_plate_half(hand.spec().layout.radius);
    d.set_item("palm_half", plate[0])?;
    d.set_item("palm_half_thickness", plate[2])?;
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

fn info_dict<'py>(
    py: Python<'py>,
    n: usize,
    flag_keys: &[&str],
    value_keys: &[&str],
    flags: Vec<Vec<bool>>,
    values: Vec<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, col) in flag_keys.iter().zip(flags) {
        d.set_item(name, out(py, &[n], &[], col))?;
    }
    for (name, col) in value_keys.iter().zip(values) {
        d.set_item(name, out(py, &[n], &[], col))?;
    }
    Ok(d)
}

/// The env arguments and the `task_config` of a constructor as JSON; a value that does
/// not convert is an argument error or a config error by where it came from.
fn overrides(
    arguments: Option<&Bound<'_, PyAny>>,
    task_config: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Json, Json)> {
    let args = match arguments {
        Some(a) => to_json(a, "").map_err(|(p, m)| argument(&p, m))?,
        None => Json::Null,
    };
    let cfg = match task_config {
        Some(c) => to_json(c, "").map_err(|(p, m)| {
            let field = if p.is_empty() {
                "task_config".into()
            } else {
                p
            };
            to_py(Error::Config(vec![deltahands_core::Problem::new(field, m)]))
        })?,
        None => Json::Null,
    };
    Ok((args, cfg))
}

fn hand_or_default(hand: Option<&PyHandSpec>, t: &TaskEntry) -> PyResult<deltahands_core::Hand> {
    match hand {
        Some(h) => Ok(h.hand.clone()),
        None => deltahands_core::preset_hand(t.default_hand).py(),
    }
}

impl PyBatch {
    /// Runs `f` on the batch under its lock, with the GIL held. A Rust panic in `f`
    /// becomes `InternalError` naming `op` (and the env, when the panic came from one
    /// env's step or reset), and the batch refuses every call after it.
    fn locked<T>(&self, op: &str, f: impl FnOnce(&mut dyn AnyBatch) -> T) -> PyResult<T> {
        let mut g = match self.inner.lock() {
            Ok(g) => g,
            Err(_) => {
                return Err(internal(format!(
                    "{op}: this env is unusable after an internal error; make a new one"
                )))
            }
        };
        if let Some(why) = &g.broken {
            return Err(internal(format!(
                "{op}: this env is unusable since an internal error ({why}); make a new one"
            )));
        }
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(g.batch.as_mut()))) {
            Ok(v) => Ok(v),
            Err(payload) => {
                let why = format!("{op}: {}", panic_text(payload.as_ref()));
                g.broken = Some(why.clone());
                Err(internal(format!(
                    "{why}. This is a bug in deltahands (a Rust panic), please report it with \
                     the env's arguments, seed and actions; the env refuses further calls"
                )))
            }
        }
    }

    /// [`Self::locked`] with the GIL released (stepping, resetting, state).
    fn detached<T: Send>(
        &self,
        py: Python<'_>,
        op: &str,
        f: impl FnOnce(&mut dyn AnyBatch) -> T + Send,
    ) -> PyResult<T> {
        py.detach(|| self.locked(op, f))
    }

    fn check_index(&self, i: usize) -> PyResult<()> {
        if i >= self.n {
            return Err(argument(
                "i",
                format!("allowed 0..={}, got {i}", self.n - 1),
            ));
        }
        Ok(())
    }

    fn step_arrays<'py>(&self, py: Python<'py>, s: StepColumns) -> PyResult<StepArrays<'py>> {
        let (n, d) = (self.n, self.obs_dim);
        Ok((
            out(py, &[n, d], &[], s.obs),
            out(py, &[n], &[], s.reward),
            out(py, &[n], &[], s.terminated),
            out(py, &[n], &[], s.truncated),
            out(py, &[s.final_obs.len() / d.max(1), d], &[], s.final_obs),
            info_dict(py, n, &self.flags, &self.values, s.flags, s.values)?,
            info_dict(
                py,
                n,
                &self.flags,
                &self.values,
                s.final_flags,
                s.final_values,
            )?,
            out(py, &[n], &[], s.info_valid),
        ))
    }
}

/// A batch of `num_envs` worlds of task `task` (short name or Gymnasium id) on
/// `num_threads` threads. `arguments`: env arguments (top-level config fields);
/// `task_config`: a partial config merged into the task's defaults.
#[pyfunction]
#[pyo3(signature = (task, hand, num_envs, num_threads, arguments=None, task_config=None))]
fn make_batch(
    py: Python<'_>,
    task: &str,
    hand: &PyHandSpec,
    num_envs: usize,
    num_threads: usize,
    arguments: Option<&Bound<'_, PyAny>>,
    task_config: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyBatch> {
    let t = find(task).py()?;
    let (args, cfg) = overrides(arguments, task_config)?;
    let h = hand.hand.clone();
    let b = py.detach(|| {
        crate::errors::guard(&format!("constructing a {} batch", t.name), || {
            (t.build)(h, num_envs, num_threads, &args, &cfg).py()
        })
    })?;
    let (flags, values) = b.info_keys();
    Ok(PyBatch {
        task: t,
        layout: b
            .layout()
            .iter()
            .map(|t| (t.name.to_string(), t.size, t.privileged))
            .collect(),
        n: b.num_envs(),
        obs_dim: b.obs_dim(),
        act_dim: b.act_dim(),
        flags,
        values,
        inner: Mutex::new(Inner {
            batch: b,
            broken: None,
        }),
    })
}

/// The registered tasks: a list of dicts with `name`, `id` and `default_hand`.
#[pyfunction]
fn tasks<'py>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
    TASKS
        .iter()
        .map(|t| {
            let d = PyDict::new(py);
            d.set_item("name", t.name)?;
            d.set_item("id", t.id)?;
            d.set_item("default_hand", t.default_hand)?;
            Ok(d)
        })
        .collect()
}

/// The default config of a task, flat, as a dict.
#[pyfunction]
fn default_config<'py>(py: Python<'py>, task: &str) -> PyResult<Bound<'py, PyAny>> {
    let t = find(task).py()?;
    from_json(py, &(t.default_config)())
}

/// The validated config of a task for `hand` (default: the task's) with `arguments` and
/// `task_config` overrides, flat, as a dict.
#[pyfunction]
#[pyo3(signature = (task, hand=None, arguments=None, task_config=None))]
fn resolve_config<'py>(
    py: Python<'py>,
    task: &str,
    hand: Option<&PyHandSpec>,
    arguments: Option<&Bound<'_, PyAny>>,
    task_config: Option<&Bound<'_, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let t = find(task).py()?;
    let (args, cfg) = overrides(arguments, task_config)?;
    let v = (t.resolve)(hand_or_default(hand, t)?, &args, &cfg).py()?;
    from_json(py, &v)
}

/// The time limit in env steps of a task's config (overrides as for `make_batch`).
#[pyfunction]
#[pyo3(signature = (task, hand=None, arguments=None, task_config=None))]
fn time_limit(
    task: &str,
    hand: Option<&PyHandSpec>,
    arguments: Option<&Bound<'_, PyAny>>,
    task_config: Option<&Bound<'_, PyAny>>,
) -> PyResult<usize> {
    let t = find(task).py()?;
    let (args, cfg) = overrides(arguments, task_config)?;
    (t.time_limit)(hand_or_default(hand, t)?, &args, &cfg).py()
}

#[pymethods]
impl PyBatch {
    /// The task's short name.
    #[getter]
    fn task(&self) -> &'static str {
        self.task.name
    }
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
        self.layout.clone()
    }
    /// The info keys of a step, flags first.
    #[getter]
    fn info_keys(&self) -> Vec<&'static str> {
        self.flags.iter().chain(&self.values).copied().collect()
    }
    /// Time limit of an episode in env steps.
    #[getter]
    fn max_episode_steps(&self) -> PyResult<usize> {
        self.locked("max_episode_steps", |b| b.time_limit())
    }
    /// Change every env's time limit (env steps) from the next step on.
    fn set_time_limit(&self, limit: usize) -> PyResult<()> {
        if limit == 0 {
            return Err(argument("max_episode_steps", "must be >= 1, got 0"));
        }
        self.locked("set_time_limit", |b| b.set_time_limit(limit))
    }
    /// When an ended episode's env starts the next: `same_step`, `next_step` or
    /// `disabled`.
    #[getter]
    fn get_autoreset_mode(&self) -> PyResult<&'static str> {
        Ok(match self.locked("autoreset_mode", |b| b.autoreset())? {
            Autoreset::SameStep => "same_step",
            Autoreset::NextStep => "next_step",
            Autoreset::Disabled => "disabled",
        })
    }
    #[setter]
    fn set_autoreset_mode(&self, mode: &str) -> PyResult<()> {
        let m = Autoreset::parse(mode).py()?;
        self.locked("autoreset_mode", |b| b.set_autoreset(m))
    }
    /// Next-step mode: the envs that reset in their next step.
    #[getter]
    fn get_pending_resets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<bool>>> {
        let p = self.locked("pending_resets", |b| b.pending_resets())?;
        Ok(out(py, &[self.n], &[], p))
    }
    #[setter]
    fn set_pending_resets(&self, pending: Vec<bool>) -> PyResult<()> {
        if pending.len() != self.n {
            return Err(argument(
                "pending_resets",
                format!("expected {} values, got {}", self.n, pending.len()),
            ));
        }
        self.locked("pending_resets", |b| b.set_pending_resets(&pending))
    }
    /// Env steps of env i's episode so far.
    fn elapsed_steps(&self, i: usize) -> PyResult<usize> {
        self.check_index(i)?;
        self.locked("elapsed_steps", |b| b.elapsed_steps(i))
    }
    /// Env i's saved state: versioned bytes with everything that changes as it steps.
    fn get_state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyBytes>> {
        self.check_index(i)?;
        let s = self.detached(py, &format!("get_state of env {i}"), |b| b.get_state(i))?;
        Ok(PyBytes::new(py, &s))
    }
    /// Restore env i from a state of `get_state` (of an env of the same task, hand and
    /// config) and return its observation.
    fn set_state<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        state: &[u8],
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        self.check_index(i)?;
        let s = state.to_vec();
        let obs = self
            .detached(py, &format!("set_state of env {i}"), |b| b.set_state(i, &s))?
            .py()?;
        Ok(out(py, &[self.obs_dim], &[], obs))
    }
    /// The resolved task config, flat, as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = self.locked("config", |b| b.config())?;
        from_json(py, &v)
    }

    /// Reset every env, or with `mask` (num_envs booleans) those where it is true; with
    /// a seed env i is reseeded `seed + i` first.
    #[pyo3(signature = (seed=None, mask=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let mask = mask.unwrap_or_else(|| vec![true; self.n]);
        if mask.len() != self.n {
            return Err(argument(
                "reset_mask",
                format!("expected {} values, got {}", self.n, mask.len()),
            ));
        }
        let obs = self.detached(py, "reset", |b| b.reset_some(&mask, seed))?;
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
        let s = self.detached(py, "step", |b| b.step(&a))?;
        self.step_arrays(py, s)
    }

    /// The single env's step (a batch of one): `action` float32 (act_dim,), checked
    /// finite and clipped to [-1, 1] here. Returns (obs, reward, terminated, truncated,
    /// info, final_obs) with Python scalars and a dict of them (the terminal step's when
    /// the episode ended), so that a step makes no array but its observations;
    /// `final_obs` is None unless the episode ended (then `obs` is the next episode's
    /// first, the batch's same-step autoreset).
    #[allow(clippy::type_complexity)]
    fn step_one<'py>(
        &self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
        Option<Bound<'py, PyArrayDyn<f32>>>,
    )> {
        if self.n != 1 {
            return Err(argument(
                "step_one",
                format!("only for a batch of one env, this one has {}", self.n),
            ));
        }
        if action.shape() != [self.act_dim] {
            return Err(argument(
                "actions",
                format!(
                    "expected shape ({},), got {:?}",
                    self.act_dim,
                    action.shape()
                ),
            ));
        }
        let a = action
            .as_slice()
            .map_err(|_| argument("actions", "must be C-contiguous"))?;
        if !a.iter().all(|v| v.is_finite()) {
            return Err(argument("actions", "values must be finite (no NaN or inf)"));
        }
        let a: Vec<f32> = a.iter().map(|v| v.clamp(-1.0, 1.0)).collect();
        let s = self.detached(py, "step", |b| b.step(&a))?;
        let done = s.terminated[0] || s.truncated[0];
        let (flags, values) = if done {
            (&s.final_flags, &s.final_values)
        } else {
            (&s.flags, &s.values)
        };
        let info = PyDict::new(py);
        for (name, col) in self.flags.iter().zip(flags) {
            info.set_item(name, col[0])?;
        }
        for (name, col) in self.values.iter().zip(values) {
            info.set_item(name, col[0])?;
        }
        let final_obs = done.then(|| out(py, &[self.obs_dim], &[], s.final_obs));
        Ok((
            out(py, &[self.obs_dim], &[], s.obs),
            f64::from(s.reward[0]),
            s.terminated[0],
            s.truncated[0],
            info,
            final_obs,
        ))
    }

    /// Task state of env i for scripted policies, a dict (see the task's docstring).
    fn task_state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.check_index(i)?;
        let d = PyDict::new(py);
        for (k, v) in self.locked("task_state", |b| b.task_state(i))? {
            d.set_item(k, from_value(py, &v)?)?;
        }
        Ok(d)
    }

    /// What a renderer needs of env i, world frame, SI units: a dict with `palm` (position,
    /// quaternion w x y z), `palm_half` and `palm_half_thickness` (the palm plate's, m), `legs` (N, 3, 2, 3) carriage and platform
    /// points, `tips` (N, 3), `tip_radius`, and `bodies`, a list of drawable bodies (dicts
    /// with `kind` box or cylinder, `pose`, `size`, `colour`, `wire`), plus the task's
    /// point sets by name (the cloth's particles under `cloth`, (n, n, 3); the cable's under
    /// `cable`, (n, 3), with its radius under `cable_radius`).
    fn render_state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.check_index(i)?;
        self.locked("render_state", |b| -> PyResult<Bound<'py, PyDict>> {
            let view = b.render(i);
            let d = hand_state(py, view.world)?;
            let mut bodies = Vec::new();
            for b in view.bodies {
                match b {
                    Drawable::Box {
                        pose,
                        half,
                        colour,
                        wire,
                    } => bodies.push(body(py, "box", pose, half.to_vec(), colour, wire)?),
                    Drawable::Cylinder {
                        pose,
                        radius,
                        half_height,
                        colour,
                        wire,
                    } => bodies.push(body(
                        py,
                        "cylinder",
                        pose,
                        vec![radius, half_height],
                        colour,
                        wire,
                    )?),
                    Drawable::Points {
                        key,
                        shape,
                        points,
                        radius,
                    } => {
                        d.set_item(key, out(py, &shape, &[], points))?;
                        if let Some(r) = radius {
                            d.set_item(format!("{key}_radius"), r)?;
                        }
                    }
                }
            }
            d.set_item("bodies", bodies)?;
            Ok(d)
        })?
    }

    /// Env 0's observation with each term's values set to its position in
    /// `observation_layout` plus 1, as its writer names it (a check of the layout).
    fn marker_observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let obs = self.locked("marker_observation", |b| b.marker_observation())?;
        Ok(out(py, &[self.obs_dim], &[], obs))
    }

    /// Make env i's next step fail (tests of physics-error handling).
    fn inject_fault(&self, i: usize) -> PyResult<()> {
        self.check_index(i)?;
        self.locked("inject_fault", |b| b.inject_fault(i))
    }

    /// Make env i's next reset or step panic (tests of `InternalError`).
    fn inject_panic(&self, i: usize) -> PyResult<()> {
        self.check_index(i)?;
        self.locked("inject_panic", |b| b.inject_panic(i))
    }
}

/// Physics-only ceiling of a task's schedule in env steps/s (see `deltahands.throughput`).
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
    let t = find(task).py()?;
    let h = hand.hand.clone();
    let steps = deltahands_sim::tasks::Common::default().physics_steps();
    py.detach(|| {
        deltahands_sim::batch::physics_ceiling(
            h,
            t.ceiling_world,
            num_worlds,
            num_threads,
            steps,
            control_steps,
        )
    })
    .py()
}

/// Seconds per substep of a task's deformable body (the default 20 x 20 cloth, the default
/// 40-particle cable) under resting fingertips, on one thread: the task's ceiling scene
/// with the body minus without (see `deltahands.throughput`).
#[pyfunction]
#[pyo3(signature = (task, hand, num_worlds=16, control_steps=100))]
fn substep_cost(
    py: Python<'_>,
    task: &str,
    hand: &PyHandSpec,
    num_worlds: usize,
    control_steps: usize,
) -> PyResult<f64> {
    let world = find(task).py()?.ceiling_world;
    let h = hand.hand.clone();
    let steps = deltahands_sim::tasks::Common::default().physics_steps();
    py.detach(|| {
        deltahands_sim::batch::deformable_substep_cost(
            h,
            world,
            num_worlds.max(1),
            steps,
            control_steps.max(1),
        )
    })
    .py()
}

/// Descriptions of the deformable bodies of a task's ceiling scene, the bodies whose
/// substeps `substep_cost` times (e.g. `["one 20 x 20 cloth"]`); empty for a task without
/// one.
#[pyfunction]
fn substep_bodies(task: &str, hand: &PyHandSpec) -> PyResult<Vec<String>> {
    let world = (find(task).py()?.ceiling_world)(&hand.hand).py()?;
    Ok(world.describe_deformables())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyBatch>()?;
    m.add_function(wrap_pyfunction!(make_batch, m)?)?;
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add_function(wrap_pyfunction!(default_config, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_config, m)?)?;
    m.add_function(wrap_pyfunction!(time_limit, m)?)?;
    m.add_function(wrap_pyfunction!(physics_ceiling, m)?)?;
    m.add_function(wrap_pyfunction!(substep_cost, m)?)?;
    m.add_function(wrap_pyfunction!(substep_bodies, m)?)?;
    Ok(())
}

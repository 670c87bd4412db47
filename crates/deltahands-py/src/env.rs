//! The batched cube environment. Python validates and converts actions; this layer
//! copies them in with the GIL held, steps with it released, and copies results out
//! into fresh arrays (never written again once returned).

use std::sync::Mutex;

use deltahands_sim::batch::BatchEnv;
use deltahands_sim::control::{ActionMode, Control};
use deltahands_sim::tasks::cube::{observation_layout, CubeConfig, Start, StepInfo};
use numpy::{PyArrayDyn, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::out;
use crate::errors::{argument, IntoPyResult};
use crate::hand::PyHandSpec;

#[pyclass(module = "deltahands._native", name = "CubeBatch", frozen)]
pub struct PyCubeBatch {
    inner: Mutex<BatchEnv>,
    layout: Vec<(&'static str, usize, bool)>,
    n: usize,
    obs_dim: usize,
    act_dim: usize,
}

/// An info key and how to read it from a step's info.
type Field<T> = (&'static str, fn(&StepInfo) -> T);

fn info_dict<'py>(py: Python<'py>, infos: &[StepInfo]) -> PyResult<Bound<'py, PyDict>> {
    let n = infos.len();
    let d = PyDict::new(py);
    let flags: [Field<bool>; 3] = [
        ("is_success", |i| i.is_success),
        ("physics_error", |i| i.physics_error),
        ("dropped", |i| i.dropped),
    ];
    for (name, f) in flags {
        d.set_item(name, out(py, &[n], &[], infos.iter().map(f).collect()))?;
    }
    let values: [Field<f64>; 2] = [
        ("goal_distance", |i| i.goal_distance),
        ("yaw_error", |i| i.yaw_error),
    ];
    for (name, f) in values {
        d.set_item(name, out(py, &[n], &[], infos.iter().map(f).collect()))?;
    }
    Ok(d)
}

impl PyCubeBatch {
    fn check_index(&self, i: usize) -> PyResult<()> {
        if i >= self.n {
            return Err(argument(
                "i",
                format!("allowed 0..={}, got {i}", self.n - 1),
            ));
        }
        Ok(())
    }
}

#[pymethods]
impl PyCubeBatch {
    #[new]
    #[pyo3(signature = (hand, num_envs, num_threads, control="actuators", action_mode="absolute", wrist=false, privileged=true, start="hand", max_episode_steps=100))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        hand: &PyHandSpec,
        num_envs: usize,
        num_threads: usize,
        control: &str,
        action_mode: &str,
        wrist: bool,
        privileged: bool,
        start: &str,
        max_episode_steps: usize,
    ) -> PyResult<Self> {
        let mut cfg = CubeConfig::new(hand.hand.clone());
        cfg.control = Control::parse(control).py()?;
        cfg.action_mode = ActionMode::parse(action_mode).py()?;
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
        let layout = observation_layout(&cfg);
        let b = BatchEnv::new(cfg, num_envs, num_threads).py()?;
        Ok(Self {
            n: b.num_envs(),
            obs_dim: b.obs_dim(),
            act_dim: b.act_dim(),
            inner: Mutex::new(b),
            layout,
        })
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
        self.layout
            .iter()
            .map(|(n, s, p)| (n.to_string(), *s, *p))
            .collect()
    }

    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let obs = py.detach(|| self.inner.lock().expect("env lock").reset(seed));
        Ok(out(py, &[self.n, self.obs_dim], &[], obs))
    }

    /// actions: float32 (num_envs, act_dim), finite, in [-1, 1] (checked by Python).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyArrayDyn<bool>>,
        Bound<'py, PyArrayDyn<bool>>,
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyDict>,
        Bound<'py, PyDict>,
    )> {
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
        let s = py.detach(|| self.inner.lock().expect("env lock").step(&a));
        let (n, d) = (self.n, self.obs_dim);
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

    /// Task state of env i for scripted policies: goal position (m), goal yaw (rad),
    /// cube half edge (m), palm position (m).
    fn task_state(&self, i: usize) -> PyResult<(Vec<f64>, f64, f64, Vec<f64>)> {
        self.check_index(i)?;
        let b = self.inner.lock().expect("env lock");
        let e = b.env(i);
        let (g, y) = e.goal();
        let palm = e.world().palm_pose().translation.vector;
        Ok((
            g.as_slice().to_vec(),
            y,
            e.cube_half(),
            palm.as_slice().to_vec(),
        ))
    }

    /// What a renderer needs of env i, world frame, SI units: a dict with `palm` (position,
    /// quaternion w x y z), `palm_half` (m), `legs` (N, 3, 2, 3) carriage and platform
    /// points, `tips` (N, 3), `tip_radius`, `cube` (position, quaternion), `cube_half`,
    /// `goal` (position, yaw).
    fn render_state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.check_index(i)?;
        let b = self.inner.lock().expect("env lock");
        let e = b.env(i);
        let w = e.world();
        let hand = w.hand();
        let n = hand.num_fingers();
        let d = PyDict::new(py);
        let pose = |p: nalgebra::Isometry3<f64>| {
            let q = p.rotation.quaternion();
            let t = p.translation.vector;
            vec![t.x, t.y, t.z, q.w, q.i, q.j, q.k]
        };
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
        d.set_item("cube", pose(w.object_pose(0)))?;
        d.set_item("cube_half", e.cube_half())?;
        let (g, y) = e.goal();
        d.set_item("goal", vec![g.x, g.y, g.z, y])?;
        Ok(d)
    }

    /// Make env i's next step fail (tests of physics-error handling).
    fn inject_fault(&self, i: usize) -> PyResult<()> {
        self.check_index(i)?;
        self.inner
            .lock()
            .expect("env lock")
            .env_mut(i)
            .inject_fault();
        Ok(())
    }
}

/// Physics-only ceiling of the cube schedule in env steps/s (see `deltahands.bench`).
#[pyfunction]
#[pyo3(signature = (hand, num_worlds, num_threads, control_steps=200))]
fn physics_ceiling(
    py: Python<'_>,
    hand: &PyHandSpec,
    num_worlds: usize,
    num_threads: usize,
    control_steps: usize,
) -> PyResult<f64> {
    let h = hand.hand.clone();
    let steps = (0.05 / deltahands_sim::Schedule::DEFAULT.dt).round() as usize;
    py.detach(|| {
        deltahands_sim::batch::physics_ceiling(h, num_worlds, num_threads, steps, control_steps)
    })
    .py()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCubeBatch>()?;
    m.add_function(wrap_pyfunction!(physics_ceiling, m)?)?;
    Ok(())
}

//! `HandSpec` and `Synergy` classes.

use deltahands_core::{preset_hand, Base, Hand, Synergy, Workspace, PRESETS, SYNERGIES};
use nalgebra::{DMatrix, DVector, Vector3};
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::arrays::{batch, out};
use crate::errors::{argument, IntoPyResult};

/// A DeltaHand: 1 to 6 soft Delta fingers on a palm, their geometry, fingertips, mount and
/// the coupling of actuators to legs (shared actuators are hardware synergies). Build one
/// with `HandSpec.preset(name)` or `HandSpec.from_toml(...)`; it is immutable and validated
/// (a bad spec raises `ConfigError` naming each field).
#[pyclass(module = "deltahands._native", name = "HandSpec", frozen)]
#[derive(Clone)]
pub struct PyHandSpec {
    pub hand: Hand,
}

fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArrayDyn<f64>> {
    let mut v = Vec::with_capacity(m.len());
    for r in 0..m.nrows() {
        for c in 0..m.ncols() {
            v.push(m[(r, c)]);
        }
    }
    out(py, &[m.nrows(), m.ncols()], &[], v)
}

fn vec3s(points: &[Vector3<f64>]) -> Vec<f64> {
    points.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

#[pymethods]
impl PyHandSpec {
    /// A preset by name; `HandSpec.presets()` lists them.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        Ok(Self {
            hand: preset_hand(name).py()?,
        })
    }

    /// The preset names (`paper-12`, `paper-9`, `paper-5`, ...).
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        PRESETS.to_vec()
    }

    /// From the path of a TOML file (str or os.PathLike: a regular file of at most 64 kB),
    /// or, for compatibility, TOML text: a str that contains a newline. A str without
    /// one is always a path (`HandSpec.from_toml_str` takes text).
    #[staticmethod]
    fn from_toml(source: &Bound<'_, PyAny>) -> PyResult<Self> {
        let py = source.py();
        let is_str = source.is_instance_of::<pyo3::types::PyString>();
        let text: String = if is_str {
            let s: String = source.extract()?;
            if s.contains('\n') {
                s
            } else {
                read(&s)?
            }
        } else if source.hasattr("__fspath__")? {
            let p: String = py
                .import("os")?
                .call_method1("fspath", (source,))?
                .extract()?;
            read(&p)?
        } else {
            return Err(argument(
                "source",
                "expected a path (str or os.PathLike) or TOML text (str)",
            ));
        };
        Ok(Self {
            hand: Hand::from_toml(&text).py()?,
        })
    }

    /// From TOML text (never read as a path; at most 64 kB).
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        Ok(Self {
            hand: Hand::from_toml(text).py()?,
        })
    }

    /// The spec as TOML text (`HandSpec.from_toml` reads it back).
    fn to_toml(&self) -> String {
        self.hand.spec().to_toml()
    }

    /// The hand as MJCF text; `base` is "fixed" (welded at the mount pose) or "free".
    #[pyo3(signature = (base="fixed"))]
    fn to_mjcf(&self, base: &str) -> PyResult<String> {
        Ok(self.hand.to_mjcf(Base::from_name(base).py()?))
    }

    /// The hand as URDF text (the kinematic tree); `urdf_loops` gives its sidecar.
    #[pyo3(signature = (base="fixed"))]
    fn to_urdf(&self, base: &str) -> PyResult<String> {
        Ok(self.hand.to_urdf(Base::from_name(base).py()?).urdf)
    }

    /// The JSON sidecar of `to_urdf(base)`: loop closures, couplings, mount, tips.
    #[pyo3(signature = (base="fixed"))]
    fn urdf_loops(&self, base: &str) -> PyResult<String> {
        Ok(self.hand.to_urdf(Base::from_name(base).py()?).loops_json)
    }

    /// The spec's name.
    #[getter]
    fn name(&self) -> String {
        self.hand.spec().name.clone()
    }
    /// Fingers, N (1 to 6).
    #[getter]
    fn num_fingers(&self) -> usize {
        self.hand.num_fingers()
    }
    /// Actuators, m (each finger has 3 legs; shared actuators drive several legs).
    #[getter]
    fn num_actuators(&self) -> usize {
        self.hand.num_actuators()
    }
    /// `C`, (3N, m): leg `3k + i` of finger k is driven by the actuator with a 1.
    #[getter]
    fn coupling<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        matrix(py, self.hand.coupling())
    }
    /// `P = (C^T C)^-1 C^T`, (m, 3N).
    #[getter]
    fn projection<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        matrix(py, self.hand.projection())
    }
    /// Upper travel of each actuator, (m,), m.
    #[getter]
    fn actuator_stroke<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let s = self.hand.actuator_stroke().to_vec();
        out(py, &[s.len()], &[], s)
    }
    /// Finger base centres (N, 3) and rotations (N, 3, 3) of the finger frames in the
    /// hand frame.
    #[allow(clippy::type_complexity)]
    fn finger_frames<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>) {
        let f = self.hand.frames();
        let o: Vec<f64> = f
            .iter()
            .flat_map(|f| [f.origin.x, f.origin.y, f.origin.z])
            .collect();
        let mut r = Vec::new();
        for fr in f {
            for i in 0..3 {
                for j in 0..3 {
                    r.push(fr.rotation[(i, j)]);
                }
            }
        }
        (
            out(py, &[f.len(), 3], &[], o),
            out(py, &[f.len(), 3, 3], &[], r),
        )
    }
    /// Geometry of finger k as a dict of lengths (m).
    fn geometry<'py>(&self, py: Python<'py>, finger: usize) -> PyResult<Bound<'py, PyDict>> {
        if finger >= self.hand.num_fingers() {
            return Err(argument(
                "finger",
                format!("allowed 0..={}, got {finger}", self.hand.num_fingers() - 1),
            ));
        }
        let g = self.hand.geometry(finger);
        let d = PyDict::new(py);
        d.set_item("base_radius", g.base_radius)?;
        d.set_item("ee_radius", g.ee_radius)?;
        d.set_item("link_length", g.link_length)?;
        d.set_item("stroke", g.stroke)?;
        Ok(d)
    }
    /// Fingertip sphere radius (m) and offset from the platform in the finger frame.
    #[getter]
    fn tip<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.hand.spec().tip;
        let d = PyDict::new(py);
        d.set_item("radius", t.radius)?;
        d.set_item("offset", t.offset.to_vec())?;
        Ok(d)
    }
    /// Where the hand is mounted: `position` (m) and `rpy` (rad) of the hand frame in the world.
    #[getter]
    fn mount<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.hand.spec().mount;
        let d = PyDict::new(py);
        d.set_item("position", m.position.to_vec())?;
        d.set_item("rpy", m.rpy.to_vec())?;
        Ok(d)
    }
    /// Actuator index of each leg, (N, 3).
    #[getter]
    fn topology(&self) -> Vec<[usize; 3]> {
        self.hand
            .spec()
            .fingers
            .iter()
            .map(|f| f.actuators)
            .collect()
    }
    /// Finger base angles around the palm, (N,), rad.
    #[getter]
    fn finger_angles(&self) -> Vec<f64> {
        self.hand.spec().fingers.iter().map(|f| f.angle).collect()
    }

    /// Hand FK: actuators (..., m) in m -> platform centres (..., N, 3) in the hand
    /// frame; `with_tip=True` returns the contact-tip centres instead.
    #[pyo3(signature = (actuators, with_tip=false))]
    fn fk<'py>(
        &self,
        py: Python<'py>,
        actuators: &Bound<'py, PyAny>,
        with_tip: bool,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let m = self.hand.num_actuators();
        let n = self.hand.num_fingers();
        let (data, lead) = batch(actuators, "actuators", &[m])?;
        let hand = &self.hand;
        let res = py.detach(|| -> Result<Vec<f64>, deltahands_core::Error> {
            let mut o = Vec::with_capacity(data.len() / m * n * 3);
            for a in data.chunks_exact(m) {
                for (k, p) in hand.fk(a)?.iter().enumerate() {
                    let p = if with_tip {
                        hand.tip_from_platform(k, p)
                    } else {
                        *p
                    };
                    o.extend_from_slice(p.as_slice());
                }
            }
            Ok(o)
        });
        Ok(out(py, &lead, &[n, 3], res.py()?))
    }

    /// Hand IK: platform targets (..., N, 3) in the hand frame -> actuators (..., m),
    /// clamped to the stroke, and per-finger reachability (..., N).
    #[allow(clippy::type_complexity)]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        tips: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<bool>>)> {
        let m = self.hand.num_actuators();
        let n = self.hand.num_fingers();
        let (data, lead) = batch(tips, "tips", &[n, 3])?;
        let hand = &self.hand;
        let (a, r) = py.detach(|| {
            let mut a = Vec::with_capacity(data.len() / (3 * n) * m);
            let mut r = Vec::with_capacity(data.len() / 3);
            let mut t = vec![Vector3::zeros(); n];
            let mut o = vec![0.0; m];
            for c in data.chunks_exact(3 * n) {
                for k in 0..n {
                    t[k] = Vector3::new(c[3 * k], c[3 * k + 1], c[3 * k + 2]);
                }
                let (legs, ok) = hand.finger_ik(&t);
                hand.project_legs(&legs, &mut o);
                a.extend_from_slice(&o);
                r.extend(ok);
            }
            (a, r)
        });
        Ok((out(py, &lead, &[m], a), out(py, &lead, &[n], r)))
    }

    /// Sampled fingertip workspace: a dict with `points` (N, r^3, 3), `finger_min`,
    /// `finger_max` (N, 3), `hand_min`, `hand_max` (3,) and `direction_extents` (N,)
    /// (the whole hand's extent along each finger's layout direction), all in m.
    #[pyo3(signature = (resolution=21))]
    fn workspace<'py>(&self, py: Python<'py>, resolution: usize) -> PyResult<Bound<'py, PyDict>> {
        if !(2..=201).contains(&resolution) {
            return Err(argument(
                "resolution",
                format!("samples per actuator, allowed 2..=201, got {resolution}"),
            ));
        }
        let hand = &self.hand;
        let ws = py.detach(|| Workspace::sample(hand, resolution));
        let n = hand.num_fingers();
        let per = ws.points[0].len();
        let d = PyDict::new(py);
        let pts: Vec<f64> = ws.points.iter().flat_map(|p| vec3s(p)).collect();
        d.set_item("points", out(py, &[n, per, 3], &[], pts))?;
        let fmin: Vec<Vector3<f64>> = ws.finger_extents.iter().map(|e| e.min).collect();
        let fmax: Vec<Vector3<f64>> = ws.finger_extents.iter().map(|e| e.max).collect();
        d.set_item("finger_min", out(py, &[n, 3], &[], vec3s(&fmin)))?;
        d.set_item("finger_max", out(py, &[n, 3], &[], vec3s(&fmax)))?;
        d.set_item(
            "hand_min",
            out(py, &[3], &[], vec3s(&[ws.hand_extents.min])),
        )?;
        d.set_item(
            "hand_max",
            out(py, &[3], &[], vec3s(&[ws.hand_extents.max])),
        )?;
        d.set_item(
            "direction_extents",
            out(py, &[n], &[], ws.direction_extents),
        )?;
        Ok(d)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyHandSpec>()
            .map(|o| o.get().hand == self.hand)
            .unwrap_or(false)
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.to_toml().hash(&mut h);
        h.finish()
    }

    fn __repr__(&self) -> String {
        format!(
            "HandSpec(name={:?}, num_fingers={}, num_actuators={})",
            self.hand.spec().name,
            self.hand.num_fingers(),
            self.hand.num_actuators()
        )
    }

    /// Pickles as its TOML text.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let ctor = py.get_type::<PyHandSpec>().getattr("from_toml_str")?;
        PyTuple::new(
            py,
            [
                ctor.into_any(),
                PyTuple::new(py, [self.to_toml()])?.into_any(),
            ],
        )
    }
}

fn read(path: &str) -> PyResult<String> {
    use std::io::Read;
    let fail = |message: String| {
        crate::errors::to_py(deltahands_core::Error::Io {
            path: path.to_string(),
            message,
        })
    };
    let limit = deltahands_core::hand::MAX_TOML_BYTES;
    // The kind of file is checked before it is opened: a FIFO would block the open.
    let meta = std::fs::metadata(path).map_err(|e| {
        fail(format!(
            "cannot read the TOML file ({}); pass an existing path, or TOML text to HandSpec.from_toml_str",
            e.kind()
        ))
    })?;
    if !meta.is_file() {
        return Err(fail("not a regular file".into()));
    }
    if meta.len() > limit as u64 {
        return Err(fail(format!(
            "{} bytes, more than the largest hand TOML accepted ({limit})",
            meta.len()
        )));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit as u64 + 1).read_to_end(&mut bytes))
        .map_err(|e| fail(format!("cannot read the TOML file ({})", e.kind())))?;
    if bytes.len() > limit {
        return Err(fail(format!(
            "more than the largest hand TOML accepted ({limit} bytes)"
        )));
    }
    String::from_utf8(bytes).map_err(|_| fail("not UTF-8 text".into()))
}

/// A software synergy: a low-dimensional latent `z` in [-1, 1]^k mapped to fingertip
/// targets and, through hand IK and the projection `P`, to actuator commands. Named ones
/// (`Synergy.names()`: `circle`, `square`, ...) or linear (`Synergy.linear`).
#[pyclass(module = "deltahands._native", name = "Synergy", frozen)]
pub struct PySynergy {
    syn: Synergy,
    hand: Hand,
}

#[pymethods]
impl PySynergy {
    /// The named synergy on `hand`; `Synergy.names()` lists them.
    #[new]
    fn new(name: &str, hand: &PyHandSpec) -> PyResult<Self> {
        Ok(Self {
            syn: Synergy::by_name(name, &hand.hand).py()?,
            hand: hand.hand.clone(),
        })
    }

    /// The named synergies.
    #[staticmethod]
    fn names() -> Vec<&'static str> {
        SYNERGIES.to_vec()
    }

    /// A linear synergy `targets = offset + S z` with S of shape (3N, k) in m.
    #[staticmethod]
    fn linear(
        hand: &PyHandSpec,
        s: &Bound<'_, PyAny>,
        offset: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let n3 = 3 * hand.hand.num_fingers();
        let (sd, lead) = batch(s, "S", &[])?;
        if lead.len() != 2 || lead[0] != n3 || lead[1] == 0 {
            return Err(argument(
                "S",
                format!("expected shape ({n3}, k) with k >= 1, got {lead:?}"),
            ));
        }
        let shape = lead;
        let (bd, _) = batch(offset, "offset", &[])?;
        let m = DMatrix::from_row_slice(shape[0], shape[1], &sd);
        let b = DVector::from_column_slice(&bd);
        Ok(Self {
            syn: Synergy::linear(&hand.hand, m, b).py()?,
            hand: hand.hand.clone(),
        })
    }

    /// The synergy's name (`linear` for `Synergy.linear`).
    #[getter]
    fn name(&self) -> String {
        self.syn.name.clone()
    }
    /// Latent dimensions, k.
    #[getter]
    fn latent_dim(&self) -> usize {
        self.syn.latent_dim()
    }
    /// Each latent dimension as `(name, low, high, unit)`: -1 maps to low, +1 to high.
    #[getter]
    fn dims(&self) -> Vec<(String, f64, f64, String)> {
        self.syn
            .dims
            .iter()
            .map(|d| (d.name.to_string(), d.low, d.high, d.unit.to_string()))
            .collect()
    }

    /// Latent (..., k) in [-1, 1] -> platform targets (..., N, 3), hand frame, m.
    fn targets<'py>(
        &self,
        py: Python<'py>,
        z: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let k = self.syn.latent_dim();
        let n = self.hand.num_fingers();
        let (data, lead) = batch(z, "z", &[k])?;
        let mut o = Vec::with_capacity(data.len() / k * n * 3);
        for c in data.chunks_exact(k) {
            o.extend(vec3s(&self.syn.targets(c).py()?));
        }
        Ok(out(py, &lead, &[n, 3], o))
    }

    /// Latent (..., k) -> actuators (..., m) through hand IK and the projection.
    fn actuators<'py>(
        &self,
        py: Python<'py>,
        z: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let k = self.syn.latent_dim();
        let m = self.hand.num_actuators();
        let (data, lead) = batch(z, "z", &[k])?;
        let mut o = Vec::with_capacity(data.len() / k * m);
        for c in data.chunks_exact(k) {
            let t = self.syn.targets(c).py()?;
            o.extend(self.hand.ik(&t).py()?.actuators);
        }
        Ok(out(py, &lead, &[m], o))
    }

    fn __repr__(&self) -> String {
        format!(
            "Synergy({:?}, latent_dim={})",
            self.syn.name,
            self.syn.latent_dim()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyHandSpec>()?;
    m.add_class::<PySynergy>()?;
    Ok(())
}

//! The grasp metric, the YCB approximations and the Table I sampling of
//! `deltahands-grasp`.

use deltahands_core::Error;
use deltahands_grasp::metric::{check_grasp, quality};
use deltahands_grasp::sampling::{evaluate, palm_poses};
use deltahands_grasp::{ycb, Contact, GraspHand, MetricParams, SamplingParams, OBJECTS};
use nalgebra::Vector3;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::arrays::{batch, out};
use crate::errors::{argument, IntoPyResult};
use crate::hand::PyHandSpec;

fn v3(d: &[f64]) -> Vector3<f64> {
    Vector3::new(d[0], d[1], d[2])
}

/// The metric's parameters: the grasp crate's defaults where `None`.
fn metric_params(mu: Option<f64>, cone_edges: Option<usize>) -> MetricParams {
    let d = MetricParams::default();
    MetricParams {
        mu: mu.unwrap_or(d.mu),
        cone_edges: cone_edges.unwrap_or(d.cone_edges),
    }
}

/// The sampler's defaults (those of `deltahands-grasp`, the one place they are set): a
/// dict with `mu`, `cone_edges`, `actuator_range` (m), `squeeze` (m), `contact_tolerance`
/// (m), `heights`, `yaws` (rad) and `palm_clearance` (m).
#[pyfunction]
fn grasp_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let p = SamplingParams::default();
    let d = PyDict::new(py);
    d.set_item("mu", p.metric.mu)?;
    d.set_item("cone_edges", p.metric.cone_edges)?;
    d.set_item("actuator_range", p.actuator_range)?;
    d.set_item("squeeze", p.squeeze)?;
    d.set_item("contact_tolerance", p.contact_tolerance)?;
    d.set_item("heights", p.heights)?;
    d.set_item("yaws", p.yaws.clone())?;
    d.set_item("palm_clearance", p.palm_clearance)?;
    Ok(d)
}

/// Force closure and epsilon of B grasps of n contacts each: points and normals
/// (B, n, 3), centres (B, 3), rho (B,); `mu` and `cone_edges` default (None) to
/// `grasp_defaults()`'s. Returns (force_closure (B,), epsilon (B,)).
#[pyfunction]
#[pyo3(signature = (points, normals, centers, rho, mu=None, cone_edges=None))]
#[allow(clippy::type_complexity)]
fn grasp_quality<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    normals: &Bound<'py, PyAny>,
    centers: &Bound<'py, PyAny>,
    rho: &Bound<'py, PyAny>,
    mu: Option<f64>,
    cone_edges: Option<usize>,
) -> PyResult<(Bound<'py, PyArrayDyn<bool>>, Bound<'py, PyArrayDyn<f64>>)> {
    let params = metric_params(mu, cone_edges);
    params.check().py()?;
    let (p, plead) = batch(points, "points", &[3])?;
    let (n, nlead) = batch(normals, "normals", &[3])?;
    let (c, clead) = batch(centers, "center", &[3])?;
    let (r, rlead) = batch(rho, "rho", &[])?;
    if plead.len() != 2 {
        return Err(argument(
            "points",
            format!("expected shape (B, n, 3), got {plead:?} + (3,)"),
        ));
    }
    if nlead != plead {
        return Err(argument(
            "normals",
            format!("expected the shape of points, {plead:?} + (3,), got {nlead:?} + (3,)"),
        ));
    }
    let (b, k) = (plead[0], plead[1]);
    if clead != [b] {
        return Err(argument(
            "center",
            format!("expected shape ({b}, 3), got {clead:?} + (3,)"),
        ));
    }
    if rlead != [b] {
        return Err(argument(
            "rho",
            format!("expected shape ({b},), got {rlead:?}"),
        ));
    }
    let grasps: Vec<Vec<Contact>> = (0..b)
        .map(|i| {
            (0..k)
                .map(|j| Contact {
                    point: v3(&p[3 * (i * k + j)..]),
                    normal: v3(&n[3 * (i * k + j)..]),
                })
                .collect()
        })
        .collect();
    for (i, g) in grasps.iter().enumerate() {
        check_grasp(g, &v3(&c[3 * i..]), r[i]).map_err(|e| match e {
            Error::Argument { name, message } => argument(&name, format!("grasp {i}: {message}")),
            other => crate::errors::to_py(other),
        })?;
    }
    let q: Vec<_> = py.detach(|| {
        crate::errors::guard("grasp.quality", || {
            Ok(grasps
                .par_iter()
                .enumerate()
                .map(|(i, g)| quality(g, &v3(&c[3 * i..]), r[i], &params))
                .collect())
        })
    })?;
    Ok((
        out(py, &[b], &[], q.iter().map(|q| q.force_closure).collect()),
        out(py, &[b], &[], q.iter().map(|q| q.epsilon).collect()),
    ))
}

/// The YCB ids of the evaluation.
#[pyfunction]
fn grasp_objects() -> Vec<&'static str> {
    OBJECTS.to_vec()
}

/// One object: id, mass (kg), center (m), rho (m), top (m) and its parts.
#[pyfunction]
fn grasp_object<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let o = ycb(name).py()?;
    let d = PyDict::new(py);
    d.set_item("id", o.id)?;
    d.set_item("mass", o.mass)?;
    d.set_item("center", [o.center.x, o.center.y, o.center.z])?;
    d.set_item("rho", o.rho)?;
    d.set_item("top", o.top)?;
    d.set_item(
        "parts",
        o.parts.iter().map(|p| format!("{p:?}")).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

/// The sampler's parameters: the grasp crate's defaults where `None`.
fn sampling_params(
    mu: Option<f64>,
    cone_edges: Option<usize>,
    actuator_range: Option<f64>,
    squeeze: Option<f64>,
    contact_tolerance: Option<f64>,
) -> PyResult<SamplingParams> {
    let d = SamplingParams::default();
    let p = SamplingParams {
        actuator_range: actuator_range.unwrap_or(d.actuator_range),
        squeeze: squeeze.unwrap_or(d.squeeze),
        contact_tolerance: contact_tolerance.unwrap_or(d.contact_tolerance),
        metric: metric_params(mu, cone_edges),
        ..d
    };
    p.check().py()?;
    Ok(p)
}

/// Samples `start..start + count` of `hand` on `object`: a dict of per-sample arrays
/// `force_closure`, `epsilon`, `contacts` (number of touching tips), `pose`,
/// `touching` (count, N), `points` and `normals` (count, N, 3; NaN where a tip does not
/// touch), `actuators` (count, m); and per pose `height`, `yaw`, `first_touch`,
/// `last_touch` (radius latents, NaN where the open hand cuts the object). The sampler's
/// parameters default (None) to `grasp_defaults()`'s.
#[pyfunction]
#[pyo3(signature = (hand, object, seed, start, count, space="actuators", mu=None, cone_edges=None, actuator_range=None, squeeze=None, contact_tolerance=None))]
#[allow(clippy::too_many_arguments)]
fn grasp_samples<'py>(
    py: Python<'py>,
    hand: &PyHandSpec,
    object: &str,
    seed: u64,
    start: usize,
    count: usize,
    space: &str,
    mu: Option<f64>,
    cone_edges: Option<usize>,
    actuator_range: Option<f64>,
    squeeze: Option<f64>,
    contact_tolerance: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let params = sampling_params(mu, cone_edges, actuator_range, squeeze, contact_tolerance)?;
    let obj = ycb(object).py()?;
    let gh = GraspHand::new(hand.hand.spec().name.clone(), hand.hand.clone(), space).py()?;
    let (poses, samples) = py.detach(|| {
        crate::errors::guard("grasp sampling", || {
            let poses = palm_poses(&gh, &obj, &params);
            let s = evaluate(&gh, &obj, &poses, &params, seed, start..start + count);
            Ok((poses, s))
        })
    })?;
    let (nf, m) = (gh.hand.num_fingers(), gh.hand.num_actuators());
    let d = sample_columns(py, &samples, count, nf, m)?;
    pose_columns(&d, &poses)?;
    Ok(d)
}

/// The per-sample arrays of `grasp_samples` (`count` samples, N fingers, m actuators).
fn sample_columns<'py>(
    py: Python<'py>,
    samples: &[deltahands_grasp::Sample],
    count: usize,
    nf: usize,
    m: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&deltahands_grasp::Sample) -> f64| samples.iter().map(f).collect();
    d.set_item(
        "force_closure",
        out(
            py,
            &[count],
            &[],
            samples.iter().map(|s| s.quality.force_closure).collect(),
        ),
    )?;
    d.set_item(
        "epsilon",
        out(py, &[count], &[], col(&|s| s.quality.epsilon)),
    )?;
    d.set_item(
        "contacts",
        out(
            py,
            &[count],
            &[],
            samples
                .iter()
                .map(|s| s.contacts.iter().flatten().count() as i64)
                .collect(),
        ),
    )?;
    d.set_item(
        "pose",
        out(
            py,
            &[count],
            &[],
            samples.iter().map(|s| s.pose as i64).collect(),
        ),
    )?;
    d.set_item(
        "touching",
        out(
            py,
            &[count, nf],
            &[],
            samples
                .iter()
                .flat_map(|s| s.contacts.iter().map(|c| c.is_some()))
                .collect(),
        ),
    )?;
    let vecs = |f: &dyn Fn(&Contact) -> Vector3<f64>| -> Vec<f64> {
        samples
            .iter()
            .flat_map(|s| s.contacts.iter())
            .flat_map(|c| c.map_or([f64::NAN; 3], |c| f(&c).into()))
            .collect()
    };
    d.set_item("points", out(py, &[count, nf, 3], &[], vecs(&|c| c.point)))?;
    d.set_item(
        "normals",
        out(py, &[count, nf, 3], &[], vecs(&|c| c.normal)),
    )?;
    d.set_item(
        "actuators",
        out(
            py,
            &[count, m],
            &[],
            samples.iter().flat_map(|s| s.actuators.clone()).collect(),
        ),
    )?;
    Ok(d)
}

/// The per-pose arrays of `grasp_samples`, added to `d`.
fn pose_columns(d: &Bound<'_, PyDict>, poses: &[deltahands_grasp::PalmPose]) -> PyResult<()> {
    let py = d.py();
    let np = poses.len();
    d.set_item(
        "height",
        out(py, &[np], &[], poses.iter().map(|p| p.height).collect()),
    )?;
    d.set_item(
        "yaw",
        out(py, &[np], &[], poses.iter().map(|p| p.yaw).collect()),
    )?;
    for (name, last) in [("first_touch", false), ("last_touch", true)] {
        let touch: Vec<f64> = poses
            .iter()
            .map(|p| {
                p.pregrasp
                    .map_or(f64::NAN, |t| if last { t.1 } else { t.0 })
            })
            .collect();
        d.set_item(name, out(py, &[np], &[], touch))?;
    }
    Ok(())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(grasp_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_quality, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_objects, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_object, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_samples, m)?)?;
    Ok(())
}

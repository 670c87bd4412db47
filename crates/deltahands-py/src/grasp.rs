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

/// Force closure and epsilon of B grasps of n contacts each: points and normals
/// (B, n, 3), centres (B, 3), rho (B,). Returns (force_closure (B,), epsilon (B,)).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn grasp_quality<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    normals: &Bound<'py, PyAny>,
    centers: &Bound<'py, PyAny>,
    rho: &Bound<'py, PyAny>,
    mu: f64,
    cone_edges: usize,
) -> PyResult<(Bound<'py, PyArrayDyn<bool>>, Bound<'py, PyArrayDyn<f64>>)> {
    let params = MetricParams { mu, cone_edges };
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

fn sampling_params(
    mu: f64,
    cone_edges: usize,
    actuator_range: f64,
    squeeze: f64,
    contact_tolerance: f64,
) -> PyResult<SamplingParams> {
    let p = SamplingParams {
        actuator_range,
        squeeze,
        contact_tolerance,
        metric: MetricParams { mu, cone_edges },
        ..SamplingParams::default()
    };
    p.check().py()?;
    Ok(p)
}

/// Samples `start..start + count` of `hand` on `object`: a dict of per-sample arrays
/// `force_closure`, `epsilon`, `contacts` (number of touching tips), `pose`,
/// `touching` (count, N), `points` and `normals` (count, N, 3; NaN where a tip does not
/// touch), `actuators` (count, m); and per pose `height`, `yaw`, `first_touch`,
/// `last_touch` (radius latents, NaN where the open hand cuts the object).
#[pyfunction]
#[pyo3(signature = (hand, object, seed, start, count, space="actuators", mu=0.5, cone_edges=8, actuator_range=0.004, squeeze=0.005, contact_tolerance=0.001))]
#[allow(clippy::too_many_arguments)]
fn grasp_samples<'py>(
    py: Python<'py>,
    hand: &PyHandSpec,
    object: &str,
    seed: u64,
    start: usize,
    count: usize,
    space: &str,
    mu: f64,
    cone_edges: usize,
    actuator_range: f64,
    squeeze: f64,
    contact_tolerance: f64,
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
    let nf = gh.hand.num_fingers();
    let m = gh.hand.num_actuators();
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
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(grasp_quality, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_objects, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_object, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_samples, m)?)?;
    Ok(())
}

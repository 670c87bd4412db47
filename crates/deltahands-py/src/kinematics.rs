//! Single-finger kinematics, batched over leading dimensions.

use deltahands_core::{DeltaGeometry, Hand, HandSpec};
use numpy::PyArrayDyn;
use pyo3::prelude::*;

use crate::arrays::{batch, out};
use crate::errors::IntoPyResult;

/// Validates a geometry by building a one-finger hand from it, so that the same rules
/// and messages apply as in a hand spec.
fn geometry(
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
) -> PyResult<DeltaGeometry> {
    let g = DeltaGeometry {
        base_radius,
        ee_radius,
        link_length,
        stroke,
    };
    let mut spec = deltahands_core::preset("one-finger").py()?;
    spec.geometry = g;
    Hand::new(HandSpec { ..spec }).py()?;
    Ok(g)
}

#[pyfunction]
#[pyo3(signature = (a, base_radius, ee_radius, link_length, stroke=0.020))]
fn delta_fk<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let g = geometry(base_radius, ee_radius, link_length, stroke)?;
    let (data, lead) = batch(a, "a", &[3])?;
    if let Some(v) = data.iter().find(|v| **v < -1e-12 || **v > stroke + 1e-12) {
        return Err(crate::errors::argument(
            "a",
            format!("actuation {v} m is outside the stroke [0, {stroke}] m"),
        ));
    }
    let res = py.detach(|| {
        let mut o = Vec::with_capacity(data.len());
        for c in data.chunks_exact(3) {
            let p = g
                .fk(&nalgebra::Vector3::new(c[0], c[1], c[2]))
                .expect("legs close over the validated stroke");
            o.extend_from_slice(p.as_slice());
        }
        o
    });
    Ok(out(py, &lead, &[3], res))
}

#[pyfunction]
#[pyo3(signature = (p, base_radius, ee_radius, link_length, stroke=0.020))]
#[allow(clippy::type_complexity)]
fn delta_ik<'py>(
    py: Python<'py>,
    p: &Bound<'py, PyAny>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<bool>>)> {
    let g = geometry(base_radius, ee_radius, link_length, stroke)?;
    let (data, lead) = batch(p, "p", &[3])?;
    let (a, r) = py.detach(|| {
        let mut a = Vec::with_capacity(data.len());
        let mut r = Vec::with_capacity(data.len() / 3);
        for c in data.chunks_exact(3) {
            let s = g.ik(&nalgebra::Vector3::new(c[0], c[1], c[2]));
            a.extend_from_slice(s.actuation.as_slice());
            r.push(s.reachable);
        }
        (a, r)
    });
    Ok((out(py, &lead, &[3], a), out(py, &lead, &[], r)))
}

#[pyfunction]
#[pyo3(signature = (a, base_radius, ee_radius, link_length, stroke=0.020))]
fn delta_jacobian<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let g = geometry(base_radius, ee_radius, link_length, stroke)?;
    let (data, lead) = batch(a, "a", &[3])?;
    let mut o = Vec::with_capacity(data.len() * 3);
    for c in data.chunks_exact(3) {
        let j = g
            .jacobian(&nalgebra::Vector3::new(c[0], c[1], c[2]))
            .ok_or_else(|| crate::errors::argument("a", "the Jacobian is singular here"))?;
        for r in 0..3 {
            for col in 0..3 {
                o.push(j[(r, col)]);
            }
        }
    }
    Ok(out(py, &lead, &[3, 3], o))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(delta_fk, m)?)?;
    m.add_function(wrap_pyfunction!(delta_ik, m)?)?;
    m.add_function(wrap_pyfunction!(delta_jacobian, m)?)?;
    Ok(())
}

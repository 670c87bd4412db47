//! The characterisation experiments of `deltahands-sim`, for the `characterize` CLI.

use deltahands_core::DeltaGeometry;
use deltahands_sim::experiments::{workspace_size, Rig, DIRECTIONS};
use deltahands_sim::PhysicsParams;
use nalgebra::Vector3;
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::out;
use crate::errors::IntoPyResult;

fn rig(base_radius: f64, ee_radius: f64, link_length: f64, stroke: f64) -> PyResult<Rig> {
    Rig::new(
        DeltaGeometry {
            base_radius,
            ee_radius,
            link_length,
            stroke,
        },
        PhysicsParams::default(),
    )
    .py()
}

/// The force profile over an n^3 actuation grid: a dict of arrays `actuation` (M, 3) m,
/// `direction` (M,) index into `directions`, `distance` (M,) m, `stroke_limited` (M,),
/// `force` (M,) N.
#[pyfunction]
#[pyo3(signature = (base_radius, ee_radius, link_length, stroke, grid=5))]
fn force_profile<'py>(
    py: Python<'py>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
    grid: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if !(2..=9).contains(&grid) {
        return Err(crate::errors::argument(
            "grid",
            format!("allowed 2..=9, got {grid}"),
        ));
    }
    let r = rig(base_radius, ee_radius, link_length, stroke)?;
    let pushes = py.detach(|| r.force_profile(grid)).py()?;
    let n = pushes.len();
    let d = PyDict::new(py);
    let act: Vec<f64> = pushes
        .iter()
        .flat_map(|p| [p.actuation.x, p.actuation.y, p.actuation.z])
        .collect();
    d.set_item("actuation", out(py, &[n, 3], &[], act))?;
    d.set_item(
        "direction",
        out(
            py,
            &[n],
            &[],
            pushes.iter().map(|p| p.direction as i64).collect(),
        ),
    )?;
    d.set_item(
        "distance",
        out(py, &[n], &[], pushes.iter().map(|p| p.distance).collect()),
    )?;
    d.set_item(
        "stroke_limited",
        out(
            py,
            &[n],
            &[],
            pushes.iter().map(|p| p.stroke_limited).collect(),
        ),
    )?;
    d.set_item(
        "force",
        out(py, &[n], &[], pushes.iter().map(|p| p.force).collect()),
    )?;
    d.set_item(
        "directions",
        DIRECTIONS.iter().map(|(n, _)| *n).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

/// Buckling experiment: the four test points (4, 3) m and the largest lateral force at
/// each (4,) N.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn buckling<'py>(
    py: Python<'py>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
) -> PyResult<(Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<f64>>)> {
    let r = rig(base_radius, ee_radius, link_length, stroke)?;
    let pts = r.buckling_points();
    let forces = py
        .detach(|| {
            pts.iter()
                .map(|p| r.max_lateral_force(p))
                .collect::<Result<Vec<_>, _>>()
        })
        .py()?;
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    Ok((
        out(py, &[pts.len(), 3], &[], flat),
        out(py, &[forces.len()], &[], forces),
    ))
}

/// Mean lateral force from the home position for each travel in `distances` (m).
#[pyfunction]
fn lateral_vs_distance<'py>(
    py: Python<'py>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
    distances: Vec<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let r = rig(base_radius, ee_radius, link_length, stroke)?;
    let f = py.detach(|| r.lateral_vs_distance(&distances)).py()?;
    Ok(out(py, &[f.len()], &[], f))
}

/// Pose error against the rigid FK over an n^3 grid, unloaded and with `load` (N) on
/// the tip: (2, 2, 3) = [unloaded, loaded] x [position m, orientation rad] x axis.
#[pyfunction]
#[pyo3(signature = (base_radius, ee_radius, link_length, stroke, grid=5, load=(0.5, 0.0, 0.0)))]
fn kinematic_error<'py>(
    py: Python<'py>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
    grid: usize,
    load: (f64, f64, f64),
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let r = rig(base_radius, ee_radius, link_length, stroke)?;
    let e = py
        .detach(|| r.kinematic_error(grid, Vector3::new(load.0, load.1, load.2)))
        .py()?;
    let flat: Vec<f64> = e.iter().flatten().flat_map(|v| [v.x, v.y, v.z]).collect();
    Ok(out(py, &[2, 2, 3], &[], flat))
}

/// Workspace extents (3,) m of one finger from an n^3 grid.
#[pyfunction]
#[pyo3(signature = (base_radius, ee_radius, link_length, stroke, grid=21))]
fn finger_workspace_size<'py>(
    py: Python<'py>,
    base_radius: f64,
    ee_radius: f64,
    link_length: f64,
    stroke: f64,
    grid: usize,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let r = rig(base_radius, ee_radius, link_length, stroke)?;
    let s = workspace_size(&r.geometry, grid);
    Ok(out(py, &[3], &[], vec![s.x, s.y, s.z]))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(force_profile, m)?)?;
    m.add_function(wrap_pyfunction!(buckling, m)?)?;
    m.add_function(wrap_pyfunction!(lateral_vs_distance, m)?)?;
    m.add_function(wrap_pyfunction!(kinematic_error, m)?)?;
    m.add_function(wrap_pyfunction!(finger_workspace_size, m)?)?;
    Ok(())
}

//! Conversion of batched float64 arrays: `(..., k)` in, flat slices inside, `(..., j)`
//! out. The Python side has already made the input a C-contiguous float64 array.

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::argument;

/// Checks that the last axes of `a` are `tail` and every value is finite; returns the
/// flat data and the leading (batch) shape.
pub fn batch(
    obj: &Bound<'_, PyAny>,
    name: &str,
    tail: &[usize],
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let a = readonly(obj, name)?;
    let shape = a.shape();
    let ok = shape.len() >= tail.len() && shape[shape.len() - tail.len()..] == *tail;
    if !ok {
        let want: Vec<String> = tail.iter().map(|t| t.to_string()).collect();
        return Err(argument(
            name,
            format!("expected shape (..., {}), got {:?}", want.join(", "), shape),
        ));
    }
    let data = a
        .as_slice()
        .map_err(|_| argument(name, "must be C-contiguous"))?
        .to_vec();
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(argument(
            name,
            format!("values must be finite, found {} at flat index {i}", data[i]),
        ));
    }
    let lead = shape[..shape.len() - tail.len()].to_vec();
    Ok((data, lead))
}

/// Any real array-like as a contiguous float64 array: numpy float64 arrays pass as
/// they are, anything else goes through `deltahands._arrays.as_f64`, which names the
/// argument when the input is not real numbers.
fn readonly<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'py, f64>>() {
        if a.is_c_contiguous() {
            return Ok(a);
        }
    }
    let conv = obj
        .py()
        .import("deltahands._arrays")?
        .call_method1("as_f64", (obj, name))?;
    conv.extract::<PyReadonlyArrayDyn<'py, f64>>()
}

pub fn out<'py, T: numpy::Element>(
    py: Python<'py>,
    lead: &[usize],
    tail: &[usize],
    data: Vec<T>,
) -> Bound<'py, PyArrayDyn<T>> {
    let mut shape = lead.to_vec();
    shape.extend_from_slice(tail);
    ArrayD::from_shape_vec(IxDyn(&shape), data)
        .expect("shape matches data")
        .into_pyarray(py)
}

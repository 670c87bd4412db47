//! Conversion between Python values and the JSON-like values of task configs (dicts,
//! lists, numbers, strings, booleans, None), and of a task's named state values.

use deltahands_sim::tasks::Value;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value as Json};

/// A Python value as JSON; the error names the path of the bad part.
pub fn to_json(obj: &Bound<'_, PyAny>, path: &str) -> Result<Json, (String, String)> {
    let bad = |msg: String| Err((path.to_string(), msg));
    if obj.is_none() {
        return Ok(Json::Null);
    }
    if obj.is_instance_of::<PyBool>() || matches!(type_name(obj).as_str(), "bool" | "bool_") {
        return Ok(Json::Bool(
            obj.extract::<bool>()
                .map_err(|e| (path.to_string(), e.to_string()))?,
        ));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Json::String(
            obj.extract::<String>()
                .map_err(|e| (path.to_string(), e.to_string()))?,
        ));
    }
    if obj.is_instance_of::<PyFloat>() || type_name(obj).starts_with("float") {
        let v: f64 = obj
            .extract()
            .map_err(|e: PyErr| (path.to_string(), e.to_string()))?;
        return match Number::from_f64(v) {
            Some(n) => Ok(Json::Number(n)),
            None => bad(format!("must be finite, got {v}")),
        };
    }
    if let Ok(v) = obj.extract::<i64>() {
        return Ok(Json::Number(v.into()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut m = Map::new();
        for (k, v) in d.iter() {
            let Ok(k) = k.extract::<String>() else {
                return bad(format!("keys must be strings, got {k}"));
            };
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            m.insert(k, to_json(&v, &p)?);
        }
        return Ok(Json::Object(m));
    }
    if obj.is_instance_of::<PyList>()
        || obj.is_instance_of::<PyTuple>()
        || obj.hasattr("tolist").unwrap_or(false)
    {
        let seq = if obj.hasattr("tolist").unwrap_or(false) {
            obj.call_method0("tolist")
                .map_err(|e| (path.to_string(), e.to_string()))?
        } else {
            obj.clone()
        };
        if !(seq.is_instance_of::<PyList>() || seq.is_instance_of::<PyTuple>()) {
            return to_json(&seq, path);
        }
        let mut out = Vec::new();
        for (i, v) in seq
            .try_iter()
            .map_err(|e| (path.to_string(), e.to_string()))?
            .enumerate()
        {
            let v = v.map_err(|e| (path.to_string(), e.to_string()))?;
            out.push(to_json(&v, &format!("{path}[{i}]"))?);
        }
        return Ok(Json::Array(out));
    }
    bad(format!(
        "expected a number, string, boolean, None, list or dict, got {}",
        type_name(obj)
    ))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_default()
}

/// A JSON value as a Python object.
pub fn from_json<'py>(py: Python<'py>, v: &Json) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Json::Null => py.None().into_bound(py),
        Json::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Json::Number(n) => match n.as_i64() {
            Some(i) if !n.is_f64() => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Json::String(s) => s.into_pyobject(py)?.into_any(),
        Json::Array(a) => {
            let items = a
                .iter()
                .map(|x| from_json(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Json::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, from_json(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A task state value as a Python object.
pub fn from_value<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Float(x) => x.into_pyobject(py)?.into_any(),
        Value::Floats(x) => x.clone().into_pyobject(py)?.into_any(),
        Value::Rows(x) => x.clone().into_pyobject(py)?.into_any(),
        Value::Int(x) => x.into_pyobject(py)?.into_any(),
        Value::Ints(x) => x.clone().into_pyobject(py)?.into_any(),
        Value::Bool(x) => PyBool::new(py, *x).to_owned().into_any(),
        Value::Text(x) => x.into_pyobject(py)?.into_any(),
    })
}

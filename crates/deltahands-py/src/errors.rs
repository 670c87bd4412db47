//! The one place where core errors become Python exceptions. The classes live in
//! `deltahands/errors.py` (they need multiple inheritance: `ConfigError` is both a
//! `DeltaHandsError` and a `ValueError`).

use deltahands_core::Error;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

fn raise(py: Python<'_>, class: &str, message: String) -> PyErr {
    let made = py
        .import("deltahands.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((message.clone(),)));
    match made {
        Ok(exc) => PyErr::from_value(exc),
        Err(_) => PyRuntimeError::new_err(message),
    }
}

pub fn to_py(err: Error) -> PyErr {
    Python::attach(|py| {
        let class = match &err {
            Error::Config(_) | Error::Toml(_) | Error::Io { .. } => "ConfigError",
            Error::UnknownName { .. } => "UnknownNameError",
            Error::Argument { .. } => "ArgumentError",
        };
        raise(py, class, err.to_string())
    })
}

/// An argument error raised by the binding's own conversions.
pub fn argument(name: &str, message: impl Into<String>) -> PyErr {
    to_py(Error::argument(name, message))
}

pub trait IntoPyResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, Error> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

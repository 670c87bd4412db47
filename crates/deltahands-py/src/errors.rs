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

/// `InternalError` (a `DeltaHandsError` and a `RuntimeError`): a bug, not bad input.
pub fn internal(message: String) -> PyErr {
    Python::attach(|py| raise(py, "InternalError", message))
}

/// The message of a caught panic's payload.
pub fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    deltahands_sim::batch::panic_message(payload)
}

/// Runs `f`, turning a Rust panic into `InternalError` naming `op` instead of pyo3's
/// `PanicException`, which derives from `BaseException` and escapes `except Exception`.
pub fn guard<T>(op: &str, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => Err(internal(format!(
            "{op}: {}. This is a bug in deltahands (a Rust panic), please report it",
            panic_text(payload.as_ref())
        ))),
    }
}

//! Python bindings of DeltaHands: conversion and error mapping only; every computation
//! is in `deltahands-core` (and `deltahands-sim`).

mod arrays;
mod env;
mod errors;
mod experiments;
mod grasp;
mod hand;
mod kinematics;
mod values;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    kinematics::register(m)?;
    hand::register(m)?;
    experiments::register(m)?;
    env::register(m)?;
    grasp::register(m)?;
    Ok(())
}

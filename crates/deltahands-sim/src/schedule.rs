//! The one physics schedule shared by the tests, the characterisation experiments, the
//! benchmarks and the environments.

use serde::{Deserialize, Serialize};

/// Step size and solver settings of a world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    /// Physics step, s.
    pub dt: f64,
    /// rapier solver iterations per step (rapier substeps inside each step).
    pub solver_iterations: usize,
    /// rapier's `length_unit`, m: how many metres make one "unit" for its internal
    /// tolerances (slop, prediction distance, corrective speed). 0.01 suits the
    /// centimetre-scale objects of this simulator.
    pub length_unit: f64,
    /// Natural frequency of rapier's contact regularisation, Hz (mass-scaled, damping
    /// ratio 1).
    pub contact_frequency: f64,
}

impl Schedule {
    /// 10 ms steps with 4 solver iterations: 5 steps per control step at 20 Hz. The
    /// fingertip springs and contacts are solved implicitly by rapier, so the step is set
    /// by contact quality, not spring stiffness; the stability tests pass at it.
    pub const DEFAULT: Schedule = Schedule {
        dt: 0.010,
        solver_iterations: 4,
        length_unit: 0.01,
        contact_frequency: 3000.0,
    };
}

impl Default for Schedule {
    fn default() -> Self {
        Self::DEFAULT
    }
}

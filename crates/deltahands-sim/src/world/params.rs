//! The physical parameters of a world and their checks.

use deltahands_core::Problem;
use serde::{Deserialize, Serialize};

use crate::actuator::ActuatorParams;
use crate::compliance::ComplianceParams;
use crate::schedule::Schedule;

/// Physical parameters of a world; every field can be randomised per episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsParams {
    pub schedule: Schedule,
    pub actuator: ActuatorParams,
    pub compliance: ComplianceParams,
    /// Moving mass of one fingertip (platform, tip and a share of the links), kg.
    pub tip_mass: f64,
    /// Friction coefficient of the TPU tip.
    pub tip_friction: f64,
    /// Largest palm speed when its pose is commanded, m/s.
    pub palm_max_speed: f64,
    /// Largest palm angular speed, rad/s.
    pub palm_max_angular_speed: f64,
    /// Gravity along world -z, m/s^2.
    pub gravity: f64,
    /// An object farther than this from the palm is an escape (a physics error), m.
    pub escape_distance: f64,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self {
            schedule: Schedule::DEFAULT,
            actuator: ActuatorParams::default(),
            compliance: ComplianceParams::default(),
            tip_mass: 0.004,
            tip_friction: 0.8,
            palm_max_speed: 0.1,
            palm_max_angular_speed: 1.0,
            gravity: 9.81,
            escape_distance: 0.5,
        }
    }
}

impl PhysicsParams {
    pub fn problems(&self) -> Vec<Problem> {
        let mut out = Vec::new();
        let mut pos = |f: &str, v: f64| {
            if !v.is_finite() || v <= 0.0 {
                out.push(Problem::new(f, format!("must be finite and > 0, got {v}")));
            }
        };
        pos("schedule.dt", self.schedule.dt);
        pos("schedule.length_unit", self.schedule.length_unit);
        pos(
            "schedule.contact_frequency",
            self.schedule.contact_frequency,
        );
        pos("actuator.max_speed", self.actuator.max_speed);
        pos("compliance.k_axial", self.compliance.k_axial);
        pos("compliance.k_bend", self.compliance.k_bend);
        pos("compliance.theta_c", self.compliance.theta_c);
        pos("compliance.buckling_force", self.compliance.buckling_force);
        pos("compliance.tilt_stiffness", self.compliance.tilt_stiffness);
        pos("compliance.max_deflection", self.compliance.max_deflection);
        pos("tip_mass", self.tip_mass);
        pos("palm_max_speed", self.palm_max_speed);
        pos("palm_max_angular_speed", self.palm_max_angular_speed);
        pos("escape_distance", self.escape_distance);
        let mut nonneg = |f: &str, v: f64| {
            if !v.is_finite() || v < 0.0 {
                out.push(Problem::new(f, format!("must be finite and >= 0, got {v}")));
            }
        };
        nonneg("actuator.lag", self.actuator.lag);
        nonneg("compliance.damping_ratio", self.compliance.damping_ratio);
        nonneg("tip_friction", self.tip_friction);
        nonneg("gravity", self.gravity);
        if self.schedule.solver_iterations == 0 || self.schedule.solver_iterations > 64 {
            out.push(Problem::new(
                "schedule.solver_iterations",
                format!("allowed 1..=64, got {}", self.schedule.solver_iterations),
            ));
        }
        out
    }
}

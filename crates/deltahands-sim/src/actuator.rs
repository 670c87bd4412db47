//! Position-servoed linear actuators (Actuonix PQ12-63-6-P).

use serde::{Deserialize, Serialize};

/// Servo model of one actuator: the measured position chases the commanded target at
/// no more than `max_speed`, optionally through a first-order lag.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorParams {
    /// Largest carriage speed, m/s. Default 0.015: the no-load speed of the PQ12 with the
    /// 63:1 gearbox in Actuonix's PQ12 datasheet (PQ12-63: 15 mm/s no load, 20 mm stroke).
    pub max_speed: f64,
    /// Time constant of the first-order lag between target and servo set-point, s
    /// (0 disables the lag).
    pub lag: f64,
}

impl Default for ActuatorParams {
    fn default() -> Self {
        Self {
            max_speed: 0.015,
            lag: 0.0,
        }
    }
}

/// State of one actuator.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Actuator {
    /// Measured position, m: what the policy observes.
    pub position: f64,
    /// Set-point after the lag, m.
    pub setpoint: f64,
    /// Commanded target, m (already within the stroke).
    pub target: f64,
}

impl Actuator {
    pub fn at(position: f64) -> Self {
        Self {
            position,
            setpoint: position,
            target: position,
        }
    }

    /// Advance by `dt` seconds within `[0, stroke]`.
    #[inline]
    pub fn step(&mut self, p: &ActuatorParams, stroke: f64, dt: f64) {
        if p.lag > 0.0 {
            let alpha = 1.0 - (-dt / p.lag).exp();
            self.setpoint += alpha * (self.target - self.setpoint);
        } else {
            self.setpoint = self.target;
        }
        let max = p.max_speed * dt;
        let d = (self.setpoint - self.position).clamp(-max, max);
        self.position = (self.position + d).clamp(0.0, stroke);
    }
}

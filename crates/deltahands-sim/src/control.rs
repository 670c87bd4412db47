//! Action spaces: how a normalised action in [-1, 1] becomes actuator targets (and palm
//! motion). Every action space of every hand goes through the same hand IK and
//! projection, so hands are compared on equal terms.

use deltahands_core::{Error, Hand, Result, Synergy, Workspace};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// What the hand part of an action commands; in configs its name (`actuators`,
/// `fingertips` or `synergy:<name>`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Control {
    /// The m actuators: -1 is retracted, +1 full stroke.
    Actuators,
    /// 3N fingertip (platform) targets, each axis mapped onto its finger's workspace box
    /// in the hand frame; through hand IK and the projection `P`, clamped to the stroke.
    Fingertips,
    /// A software synergy's latent vector.
    Synergy(String),
}

impl Control {
    /// `actuators`, `fingertips` or `synergy:<name>`.
    pub fn parse(s: &str) -> Result<Control> {
        match s {
            "actuators" => Ok(Control::Actuators),
            "fingertips" => Ok(Control::Fingertips),
            _ => match s.strip_prefix("synergy:") {
                Some(name) => Ok(Control::Synergy(name.to_string())),
                None => Err(Error::argument(
                    "control",
                    format!(
                        "unknown control `{s}`; allowed: actuators, fingertips, synergy:<name> with <name> in {}",
                        deltahands_core::SYNERGIES.join(", ")
                    ),
                )),
            },
        }
    }
}

impl TryFrom<String> for Control {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        Control::parse(&s).map_err(|e| match e {
            Error::Argument { message, .. } => message,
            other => other.to_string(),
        })
    }
}

impl From<Control> for String {
    fn from(c: Control) -> String {
        match c {
            Control::Actuators => "actuators".into(),
            Control::Fingertips => "fingertips".into(),
            Control::Synergy(name) => format!("synergy:{name}"),
        }
    }
}

/// `absolute`: the action is the target; `delta`: the action moves the target by at most
/// `delta_scale` (in the same normalised units) per step, and the accumulated target is
/// kept in [-1, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    Absolute,
    Delta,
}

impl ActionMode {
    pub fn parse(s: &str) -> Result<ActionMode> {
        match s {
            "absolute" => Ok(ActionMode::Absolute),
            "delta" => Ok(ActionMode::Delta),
            _ => Err(Error::argument(
                "action_mode",
                format!("unknown action mode `{s}`; allowed: absolute, delta"),
            )),
        }
    }
}

/// Largest change of a normalised target per step in delta mode.
pub const DELTA_SCALE: f64 = 0.1;
/// Wrist speed limits: translation m/s, yaw rad/s (about a Franka carrying the hand).
pub const WRIST_SPEED: f64 = 0.1;
pub const WRIST_YAW_RATE: f64 = 1.0;

/// The compiled map from the hand part of an action to actuator targets.
#[derive(Debug, Clone)]
pub struct ActionMap {
    pub control: Control,
    pub mode: ActionMode,
    /// Adds 4 wrist dimensions (x, y, z velocity and yaw rate, each in [-1, 1]), or 3
    /// without `wrist_yaw`.
    pub wrist: bool,
    pub wrist_yaw: bool,
    synergy: Option<Synergy>,
    boxes: Vec<(Vector3<f64>, Vector3<f64>)>,
    hand_dim: usize,
}

impl ActionMap {
    pub fn new(hand: &Hand, control: Control, mode: ActionMode, wrist: bool) -> Result<ActionMap> {
        let mut synergy = None;
        let mut boxes = Vec::new();
        let hand_dim = match &control {
            Control::Actuators => hand.num_actuators(),
            Control::Fingertips => {
                let ws = Workspace::sample(hand, 11);
                boxes = ws.finger_extents.iter().map(|e| (e.min, e.max)).collect();
                3 * hand.num_fingers()
            }
            Control::Synergy(name) => {
                let s = Synergy::by_name(name, hand)?;
                let k = s.latent_dim();
                synergy = Some(s);
                k
            }
        };
        Ok(ActionMap {
            control,
            mode,
            wrist,
            wrist_yaw: true,
            synergy,
            boxes,
            hand_dim,
        })
    }

    pub fn hand_dim(&self) -> usize {
        self.hand_dim
    }

    pub fn dim(&self) -> usize {
        self.hand_dim + self.wrist_dim()
    }

    /// Wrist dimensions of the action: 0, 3 (x, y, z) or 4 (and yaw).
    pub fn wrist_dim(&self) -> usize {
        match (self.wrist, self.wrist_yaw) {
            (false, _) => 0,
            (true, false) => 3,
            (true, true) => 4,
        }
    }

    /// The normalised hand target that holds actuators `a` (m) still: the starting point
    /// of delta mode after a reset.
    pub fn target_from_actuators(&self, hand: &Hand, a: &[f64]) -> Vec<f64> {
        match &self.control {
            Control::Actuators => a
                .iter()
                .zip(hand.actuator_stroke())
                .map(|(v, s)| 2.0 * v / s - 1.0)
                .collect(),
            Control::Fingertips => {
                let tips = hand.fk(a).expect("actuators in stroke");
                tips.iter()
                    .zip(&self.boxes)
                    .flat_map(|(t, (lo, hi))| {
                        (0..3)
                            .map(|i| {
                                (2.0 * (t[i] - lo[i]) / (hi[i] - lo[i]) - 1.0).clamp(-1.0, 1.0)
                            })
                            .collect::<Vec<_>>()
                    })
                    .collect()
            }
            // A synergy has no exact inverse: delta mode starts from the latent whose
            // actuators come closest to `a` (so a reset's grasp is held, not dropped).
            Control::Synergy(_) => self.fit_latent(hand, a),
        }
    }

    /// The latent in [-1, 1]^k whose actuators are closest to `a` (least squares over the
    /// strokes, damped Gauss-Newton with a finite-difference Jacobian from the mid-range).
    fn fit_latent(&self, hand: &Hand, a: &[f64]) -> Vec<f64> {
        let k = self.hand_dim;
        let m = a.len();
        let stroke = hand.actuator_stroke();
        let mut z = vec![0.0; k];
        let mut out = vec![0.0; m];
        let residual = |z: &[f64], out: &mut Vec<f64>| -> Vec<f64> {
            self.actuators(hand, z, out);
            out.iter()
                .zip(a)
                .zip(stroke)
                .map(|((o, t), s)| (o - t) / s)
                .collect()
        };
        let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
        let mut r = residual(&z, &mut out);
        let eps = 1e-4;
        for _ in 0..30 {
            let mut jac = nalgebra::DMatrix::zeros(m, k);
            for j in 0..k {
                let mut zp = z.clone();
                zp[j] += eps;
                let rp = residual(&zp, &mut out);
                for i in 0..m {
                    jac[(i, j)] = (rp[i] - r[i]) / eps;
                }
            }
            let rv = nalgebra::DVector::from_column_slice(&r);
            let jt = jac.transpose();
            let lhs = &jt * &jac + nalgebra::DMatrix::identity(k, k) * 1e-6;
            let Some(step) = lhs.lu().solve(&(-(&jt * rv))) else {
                break;
            };
            let next: Vec<f64> = z
                .iter()
                .zip(step.iter())
                .map(|(v, d)| (v + d).clamp(-1.0, 1.0))
                .collect();
            let rn = residual(&next, &mut out);
            if cost(&rn) >= cost(&r) {
                break;
            }
            let moved = next
                .iter()
                .zip(&z)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            z = next;
            r = rn;
            if moved < 1e-7 {
                break;
            }
        }
        z
    }

    /// Actuator targets (m) for a normalised hand target `z` (each in [-1, 1]).
    pub fn actuators(&self, hand: &Hand, z: &[f64], out: &mut [f64]) {
        match &self.control {
            Control::Actuators => {
                for ((o, v), s) in out.iter_mut().zip(z).zip(hand.actuator_stroke()) {
                    *o = 0.5 * (v + 1.0) * s;
                }
            }
            Control::Fingertips => {
                let tips: Vec<Vector3<f64>> = self
                    .boxes
                    .iter()
                    .enumerate()
                    .map(|(k, (lo, hi))| {
                        Vector3::from_fn(|i, _| {
                            lo[i] + 0.5 * (z[3 * k + i] + 1.0) * (hi[i] - lo[i])
                        })
                    })
                    .collect();
                let (legs, _) = hand.finger_ik(&tips);
                hand.project_legs(&legs, out);
            }
            Control::Synergy(_) => {
                let s = self.synergy.as_ref().expect("built with the synergy");
                let tips = s.targets_unchecked(z);
                let (legs, _) = hand.finger_ik(&tips);
                hand.project_legs(&legs, out);
            }
        }
    }
}

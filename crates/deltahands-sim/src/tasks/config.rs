//! Task configs: the settings every task shares ([`Common`]) and a task's own parameters
//! (its [`super::Task::Params`]), seen from outside as one flat object: the Python
//! `task_config` dicts, `deltahands.tasks.default_config(name)` and the training YAML's
//! `env.task_config`. Defaults are written once, here and in each task module's
//! `Default`; an override names only the fields it changes, nested objects field by field.
//!
//! Errors name the field by its dotted path. A value that does not convert to its field's
//! type (or domain, for the few typed domains such as [`Positive`]) is an argument error
//! when it came as an env argument and a config error when it came in `task_config`; a
//! config that converts but fails a task's validation is always a config error.

use std::fmt::Debug;
use std::num::NonZeroUsize;

use deltahands_core::{Error, Hand, Problem, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::control::{ActionMode, Control};
use crate::world::PhysicsParams;

/// What a task's parameters must be: a serde struct with defaults.
pub trait Params:
    Serialize + DeserializeOwned + Default + Clone + Debug + Send + Sync + 'static
{
}
impl<T: Serialize + DeserializeOwned + Default + Clone + Debug + Send + Sync + 'static> Params
    for T
{
}

/// The default control period, s (20 Hz): the tasks' `control_dt` and the throughput
/// measurements' env step.
pub const CONTROL_DT: f64 = 0.05;

/// The settings every task shares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Common {
    /// What the hand part of an action commands: `actuators`, `fingertips` or
    /// `synergy:<name>`.
    pub control: Control,
    /// `absolute` (the action is the target) or `delta` (it moves the target).
    pub action_mode: ActionMode,
    /// Include the privileged observation terms (what a real DeltaHand cannot sense).
    pub privileged: bool,
    /// Control period, s ([`CONTROL_DT`], 0.05: 20 Hz).
    pub control_dt: f64,
    /// Time limit in env steps; `None` (null) picks the task's default for its level.
    pub max_episode_steps: Option<NonZeroUsize>,
    /// Weight of the action penalty: this times |a|^2 is subtracted from every step's
    /// reward (`a` the normalised action).
    pub action_penalty: f64,
    /// The world's physical parameters (schedule, actuators, compliance, tips).
    pub physics: PhysicsParams,
}

impl Default for Common {
    fn default() -> Self {
        Self {
            control: Control::Actuators,
            action_mode: ActionMode::Absolute,
            privileged: true,
            control_dt: CONTROL_DT,
            max_episode_steps: None,
            action_penalty: 0.01,
            physics: PhysicsParams::default(),
        }
    }
}

impl Common {
    /// The top-level names of the common fields, in the flat view.
    pub const FIELDS: &'static [&'static str] = &[
        "control",
        "action_mode",
        "privileged",
        "control_dt",
        "max_episode_steps",
        "action_penalty",
        "physics",
    ];

    /// Physics steps per env step.
    pub fn physics_steps(&self) -> usize {
        (self.control_dt / self.physics.schedule.dt)
            .round()
            .max(1.0) as usize
    }

    fn check(&self, p: &mut Vec<Problem>) {
        for q in self.physics.problems() {
            p.push(Problem::new(format!("physics.{}", q.field), q.message));
        }
        if !(self.control_dt.is_finite() && self.control_dt >= self.physics.schedule.dt) {
            p.push(Problem::new(
                "control_dt",
                format!(
                    "must be finite and at least the physics step ({} s), got {}",
                    self.physics.schedule.dt, self.control_dt
                ),
            ));
            // Two valid values in the wrong order: either may be the one to change, so
            // both fields are named.
            let dt = self.physics.schedule.dt;
            if self.control_dt.is_finite() && self.control_dt > 0.0 && dt.is_finite() && dt > 0.0 {
                p.push(Problem::new(
                    "physics.schedule.dt",
                    format!(
                        "must be at most control_dt ({} s), got {dt}",
                        self.control_dt
                    ),
                ));
            }
        }
        if !(self.action_penalty.is_finite() && self.action_penalty >= 0.0) {
            p.push(Problem::new(
                "action_penalty",
                format!("must be finite and >= 0, got {}", self.action_penalty),
            ));
        }
    }
}

/// A finite number > 0 (its domain is part of its type, so a bad value is refused where it
/// is converted).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct Positive(f64);

impl Positive {
    pub fn new(v: f64) -> Option<Positive> {
        (v.is_finite() && v > 0.0).then_some(Positive(v))
    }
    pub fn get(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for Positive {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        Positive::new(v).ok_or_else(|| format!("must be a finite number > 0, got {v}"))
    }
}

impl From<Positive> for f64 {
    fn from(p: Positive) -> f64 {
        p.0
    }
}

/// Everything a task's worlds are built from: the hand, the common settings and the
/// task's own parameters.
#[derive(Debug, Clone)]
pub struct TaskConfig<P> {
    pub hand: Hand,
    pub common: Common,
    pub task: P,
}

/// Where an override came from, which decides the error kind of a bad value.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Origin {
    Argument,
    Config,
}

impl<P: Params> TaskConfig<P> {
    /// The defaults, for `hand`.
    pub fn new(hand: Hand) -> Self {
        Self {
            hand,
            common: Common::default(),
            task: P::default(),
        }
    }

    /// The flat view: the common fields and the task's, one object.
    pub fn to_value(&self) -> Value {
        let mut m = match serde_json::to_value(&self.common).expect("common config serialises") {
            Value::Object(m) => m,
            _ => unreachable!("a struct serialises to an object"),
        };
        match serde_json::to_value(&self.task).expect("task params serialise") {
            Value::Object(t) => m.extend(t),
            _ => unreachable!("task params are a struct"),
        }
        Value::Object(m)
    }

    /// The defaults with `task_config` merged in field by field, then the env arguments
    /// (top-level fields) on top: an argument wins over the same field in `task_config`.
    /// Unknown fields are errors naming their path and the allowed names. The result is not yet validated
    /// (the task does that when it builds).
    pub fn with_overrides(hand: Hand, arguments: &Value, task_config: &Value) -> Result<Self> {
        let defaults = Self::new(hand);
        let mut flat = defaults.to_value();
        let mut problems = Vec::new();
        let mut origin: Vec<(String, Origin)> = Vec::new();
        for (what, v, o) in [
            ("task_config", task_config, Origin::Config),
            ("arguments", arguments, Origin::Argument),
        ] {
            match v {
                Value::Null => {}
                Value::Object(m) => {
                    for k in m.keys() {
                        origin.retain(|(n, _)| n != k);
                        origin.push((k.clone(), o));
                    }
                    if o == Origin::Argument {
                        // Env arguments are top-level fields and replace the field whole,
                        // over `task_config`.
                        let top = flat.as_object_mut().expect("object");
                        for (k, val) in m {
                            match top.get_mut(k) {
                                Some(slot) => *slot = val.clone(),
                                None => {
                                    return Err(Error::argument(
                                        k.clone(),
                                        format!("not a field of this task; allowed: {}", keys(top)),
                                    ))
                                }
                            }
                        }
                    } else {
                        merge(&mut flat, v, "", &mut problems);
                    }
                }
                _ => problems.push(Problem::new(
                    what,
                    format!("expected a mapping of field names to values, got {v}"),
                )),
            }
        }
        if !problems.is_empty() {
            return Err(Error::Config(problems));
        }
        let origin_of = |path: &str| {
            let top = path.split(['.', '[']).next().unwrap_or(path);
            origin
                .iter()
                .find(|(n, _)| n == top)
                .map_or(Origin::Config, |(_, o)| *o)
        };
        let Value::Object(all) = flat else {
            unreachable!("the flat view is an object")
        };
        let (common, task): (Map<String, Value>, Map<String, Value>) = all
            .into_iter()
            .partition(|(k, _)| Common::FIELDS.contains(&k.as_str()));
        let common: Common = convert(Value::Object(common), &origin_of)?;
        let task: P = convert(Value::Object(task), &origin_of)?;
        Ok(Self {
            hand: defaults.hand,
            common,
            task,
        })
    }

    /// Every problem of the common part (the task adds its own).
    pub fn check_common(&self, p: &mut Vec<Problem>) {
        self.common.check(p);
    }
}

fn keys(m: &Map<String, Value>) -> String {
    m.keys().cloned().collect::<Vec<_>>().join(", ")
}

fn join(path: &str, k: &str) -> String {
    if path.is_empty() {
        k.to_string()
    } else {
        format!("{path}.{k}")
    }
}

/// Merge `over` into `into`: objects field by field (a field must exist in `into`), any
/// other value replaces the field.
fn merge(into: &mut Value, over: &Value, path: &str, problems: &mut Vec<Problem>) {
    let (Value::Object(a), Value::Object(b)) = (&mut *into, over) else {
        *into = over.clone();
        return;
    };
    for (k, v) in b {
        let p = join(path, k);
        let allowed = keys(a);
        match a.get_mut(k) {
            None => problems.push(Problem::new(
                p,
                format!("unknown field; allowed: {allowed}"),
            )),
            Some(slot) if slot.is_object() && v.is_object() => merge(slot, v, &p, problems),
            Some(slot) => *slot = v.clone(),
        }
    }
}

fn convert<T: DeserializeOwned>(v: Value, origin_of: &dyn Fn(&str) -> Origin) -> Result<T> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let message = e.inner().to_string();
        match origin_of(&path) {
            Origin::Argument => Error::argument(path, message),
            Origin::Config => Error::Config(vec![Problem::new(path, message)]),
        }
    })
}

//! Tasks: one module per task, each with its own default config, all run by the same
//! episode skeleton ([`TaskEnv`]) and batch ([`crate::batch::BatchEnv`]), and listed once
//! in [`registry`], which is what the bindings read.
//!
//! A task module implements [`Task`]: its parameters (a serde struct with its defaults),
//! its scene, its per-episode randomisation, its observation terms, its reward and
//! episode end, its state for scripted policies and what a renderer draws. Everything
//! that is the same for every task (the hand's action and observation terms, the time
//! limit, physics errors, the action penalty) lives in [`env`].

pub mod bounds;
pub mod cable;
pub mod cap;
pub mod cloth;
pub mod config;
pub mod cube;
pub mod driver;
pub mod env;
pub mod obs;
pub mod registry;
pub mod report;
pub mod scan;
pub mod state;

use deltahands_core::{Hand, Problem, Result};
use rand_pcg::Pcg64;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::World;
pub use config::{Common, Params, TaskConfig};
pub use env::{Cx, TaskEnv};
pub use obs::{ObsWriter, Part, Term};
pub use report::{Drawable, Value};

/// Config checks shared by the tasks: a range `[low, high]` with `lo <= low <= high <= hi`.
pub(crate) fn check_range(p: &mut Vec<Problem>, name: &str, r: [f64; 2], lo: f64, hi: f64) {
    if !(r[0].is_finite() && r[1].is_finite() && r[0] >= lo && r[0] <= r[1] && r[1] <= hi) {
        p.push(Problem::new(
            name,
            format!("need finite {lo} <= low <= high <= {hi}, got {r:?}"),
        ));
    }
}

/// A finite value > 0.
pub(crate) fn check_positive(p: &mut Vec<Problem>, name: &str, v: f64) {
    if !(v.is_finite() && v > 0.0) {
        p.push(Problem::new(
            name,
            format!("must be finite and > 0, got {v}"),
        ));
    }
}

/// A task that needs at least `k` fingers.
pub(crate) fn check_fingers(p: &mut Vec<Problem>, hand: &Hand, task: &str, k: usize, why: &str) {
    if hand.num_fingers() < k {
        p.push(Problem::new(
            "hand",
            format!("the {task} task needs at least {k} fingers{why}"),
        ));
    }
}

/// What a task reports per step besides observation, reward, `is_success` and
/// `physics_error` (which every task reports, first): named flags and values in a fixed
/// order (the Python info keys).
pub trait TaskInfo: Copy + Default + Send + Sync {
    /// Names of the boolean entries.
    const FLAGS: &'static [&'static str];
    /// Names of the real-valued entries.
    const VALUES: &'static [&'static str];
    fn flag(&self, k: usize) -> bool;
    fn value(&self, k: usize) -> f64;
}

/// The outcome of one env step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOut<I> {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    /// The task's success criterion holds.
    pub is_success: bool,
    /// The physics failed (non-finite state, a body escaping): the episode is truncated
    /// with zero reward.
    pub physics_error: bool,
    pub info: I,
}

/// What a task's scoring of a step returns (the skeleton adds the action penalty, the
/// time limit and physics errors).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Score<I> {
    pub reward: f64,
    pub success: bool,
    pub terminated: bool,
    pub info: I,
}

/// Whether the wrist carries the palm, and how far from home (m per axis, `low <= 0 <=
/// high`); with `yaw` its yaw rate is an action too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wrist {
    Off,
    On {
        yaw: bool,
        low: [f64; 3],
        high: [f64; 3],
    },
}

impl Wrist {
    /// The in-hand tasks' optional wrist: x, y, z and yaw within
    /// [`driver::WRIST_RANGE`] of home per axis when `on`.
    pub fn optional(on: bool) -> Wrist {
        if on {
            Wrist::On {
                yaw: true,
                low: [-driver::WRIST_RANGE; 3],
                high: [driver::WRIST_RANGE; 3],
            }
        } else {
            Wrist::Off
        }
    }
}

/// One task: its parameters, scene and rules. The world, the driver (actions to actuator
/// targets and palm motion) and the episode's bookkeeping belong to [`TaskEnv`]; a task
/// keeps only its own per-episode state (goals, counters), which is serialisable: it is
/// part of an env's saved state.
pub trait Task: Sized + Send + Serialize + DeserializeOwned + 'static {
    /// The task's own settings (serde, with defaults; every field with its unit).
    type Params: Params;
    type Info: TaskInfo;
    /// Short name (`cube`) and Gymnasium id (`DeltaHands/CubeReposition-v0`).
    const NAME: &'static str;
    const ID: &'static str;

    /// Push every problem of a config (its common part is checked by the skeleton).
    fn check(cfg: &TaskConfig<Self::Params>, problems: &mut Vec<Problem>);
    /// The wrist of this config.
    fn wrist(cfg: &TaskConfig<Self::Params>) -> Wrist;
    /// The time limit in env steps when `max_episode_steps` is not set.
    fn default_time_limit(cfg: &TaskConfig<Self::Params>) -> usize;
    /// The task's observation terms, public ones then privileged ones, in the order
    /// [`Task::observe`] writes them (the skeleton puts the hand's terms first and the
    /// fingertips' privileged terms before the task's privileged ones).
    fn terms(cfg: &TaskConfig<Self::Params>) -> Vec<Term>;
    /// The world with the palm at home, and the task's state.
    fn build(cfg: &TaskConfig<Self::Params>) -> Result<(World, Self)>;
    /// Start an episode in a world restored to its base: draw the episode's parameters
    /// from `rng` and place everything (palm through `cx.driver.place_palm`).
    fn reset(&mut self, cx: &mut Cx<Self::Params>, rng: &mut Pcg64);
    /// Whether a task state decoded from bytes (the floats already scanned) fits this
    /// env (`self` is the env's own): its lists of the env's sizes, its indices in range.
    fn check_state(&self, _decoded: &Self) -> std::result::Result<(), String> {
        Ok(())
    }
    /// Score a step whose physics succeeded.
    fn score(&mut self, cx: &Cx<Self::Params>) -> Score<Self::Info>;
    /// Write the terms of `part`, in [`Task::terms`] order.
    fn observe(&self, cx: &Cx<Self::Params>, part: Part, w: &mut ObsWriter);
    /// The task's state for scripted policies (named values, SI units).
    fn state(&self, cx: &Cx<Self::Params>) -> Vec<(&'static str, Value)>;
    /// The task's bodies for a renderer (the hand and the world's extra bodies, such as a
    /// cloth or a cable, are drawn from the world).
    fn draw(&self, cx: &Cx<Self::Params>) -> Vec<Drawable>;
    /// One world of the task's held situation for the physics-only throughput ceiling
    /// (the hand holding the object still), with no task logic.
    fn ceiling_world(hand: &Hand) -> Result<World>;
}

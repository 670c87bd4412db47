//! Tasks: one module per task, each with its own default config, all stepped by the
//! same batch ([`crate::batch::BatchEnv`]) through the [`Task`] trait.

pub mod cap;
pub mod cloth;
pub mod cube;
pub mod driver;

use std::sync::Arc;

use deltahands_core::{Problem, Result};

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

/// What a task reports per step besides observation and reward: named flags and values,
/// in a fixed order (the Python info keys).
pub trait TaskInfo: Copy + Default + Send + Sync {
    /// Names of the boolean entries (`is_success` and `physics_error` first).
    const FLAGS: &'static [&'static str];
    /// Names of the real-valued entries.
    const VALUES: &'static [&'static str];
    fn flag(&self, k: usize) -> bool;
    fn value(&self, k: usize) -> f64;
    /// Mark the step as ended by a physics error.
    fn set_physics_error(&mut self);
}

/// The outcome of one env step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOut<I> {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: I,
}

/// One world with its task state; the batch is a vector of these.
pub trait Task: Send + Sized {
    type Config: Send + Sync;
    type Info: TaskInfo;
    fn new(cfg: Arc<Self::Config>) -> Result<Self>;
    fn obs_dim(&self) -> usize;
    fn action_dim(&self) -> usize;
    /// Reseed the env's own generator (env i of a batch gets `seed + i`).
    fn seed(&mut self, seed: u64);
    fn reset(&mut self, obs: &mut [f32]);
    /// Apply one action (validated: `action_dim` finite values in [-1, 1]).
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut<Self::Info>;
    /// The next physics step fails (tests of error handling).
    fn inject_fault(&mut self);
    fn world(&self) -> &crate::World;
}

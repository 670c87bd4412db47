//! The one list of tasks, and the task-erased batch the bindings hold. Adding a task is
//! its module and one line in [`TASKS`].

use deltahands_core::{Error, Hand, Result};
use serde_json::Value as Json;

use super::env::time_limit;
use super::{cable::CableTask, cap::CapTask, cloth::ClothTask, cube::CubeTask};
use super::{Drawable, Task, TaskConfig, TaskInfo, Term, Value};
use crate::batch::{Autoreset, BatchEnv};
use crate::World;

/// Builds a batch: hand, number of envs, threads, env arguments, `task_config`.
pub type BuildFn = fn(Hand, usize, usize, &Json, &Json) -> Result<Box<dyn AnyBatch>>;

/// A task as the outside sees it: names, defaults and constructors, with no type
/// parameters.
pub struct TaskEntry {
    /// Short name (`cube`).
    pub name: &'static str,
    /// Gymnasium id (`DeltaHands/CubeReposition-v0`).
    pub id: &'static str,
    /// The hand a task uses when none is given.
    pub default_hand: &'static str,
    /// The default config, flat (see [`super::config`]).
    pub default_config: fn() -> Json,
    /// The config of `hand` with env `arguments` and `task_config` overrides, flat and
    /// validated.
    pub resolve: fn(Hand, &Json, &Json) -> Result<Json>,
    /// A batch of `num_envs` worlds on `num_threads` threads.
    pub build: BuildFn,
    /// The time limit in env steps of a config (overrides as for `build`).
    pub time_limit: fn(Hand, &Json, &Json) -> Result<usize>,
    /// One world of the task's held situation (see [`Task::ceiling_world`]).
    pub ceiling_world: fn(&Hand) -> Result<World>,
}

const fn entry<T: Task>() -> TaskEntry {
    TaskEntry {
        name: T::NAME,
        id: T::ID,
        default_hand: "paper-9",
        default_config: default_config::<T>,
        resolve: resolve::<T>,
        build: build::<T>,
        time_limit: limit::<T>,
        ceiling_world: T::ceiling_world,
    }
}

/// Every task, in the order the docs list them.
pub static TASKS: &[TaskEntry] = &[
    entry::<CubeTask>(),
    entry::<CapTask>(),
    entry::<ClothTask>(),
    entry::<CableTask>(),
];

/// The task named `name` (short name or Gymnasium id).
pub fn find(name: &str) -> Result<&'static TaskEntry> {
    TASKS
        .iter()
        .find(|t| t.name == name || t.id == name)
        .ok_or_else(|| Error::UnknownName {
            kind: "task",
            name: name.to_string(),
            allowed: TASKS.iter().map(|t| t.name.to_string()).collect(),
        })
}

fn default_hand() -> Hand {
    deltahands_core::preset_hand("paper-9").expect("the paper-9 preset")
}

fn default_config<T: Task>() -> Json {
    TaskConfig::<T::Params>::new(default_hand()).to_value()
}

/// A config with its overrides, validated.
pub fn config<T: Task>(
    hand: Hand,
    arguments: &Json,
    task_config: &Json,
) -> Result<TaskConfig<T::Params>> {
    let cfg = TaskConfig::<T::Params>::with_overrides(hand, arguments, task_config)?;
    super::env::check::<T>(&cfg)?;
    Ok(cfg)
}

fn resolve<T: Task>(hand: Hand, arguments: &Json, task_config: &Json) -> Result<Json> {
    Ok(config::<T>(hand, arguments, task_config)?.to_value())
}

fn limit<T: Task>(hand: Hand, arguments: &Json, task_config: &Json) -> Result<usize> {
    Ok(time_limit::<T>(&config::<T>(hand, arguments, task_config)?))
}

fn build<T: Task>(
    hand: Hand,
    num_envs: usize,
    num_threads: usize,
    arguments: &Json,
    task_config: &Json,
) -> Result<Box<dyn AnyBatch>> {
    let cfg = config::<T>(hand, arguments, task_config)?;
    Ok(Box::new(BatchEnv::<T>::new(cfg, num_envs, num_threads)?))
}

/// One batched step with the infos as named columns (one entry per env): flags first,
/// `is_success` and `physics_error` leading.
#[derive(Debug, Clone, Default)]
pub struct StepColumns {
    pub obs: Vec<f32>,
    pub reward: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub final_obs: Vec<f32>,
    /// Whose entries of `flags` and `values` hold a step's outcome (see
    /// [`crate::batch::BatchStep::info_valid`]).
    pub info_valid: Vec<bool>,
    /// Per flag key, per env: the values (false where not `info_valid`).
    pub flags: Vec<Vec<bool>>,
    pub values: Vec<Vec<f64>>,
    /// The same for the terminal step of the envs that ended (default elsewhere).
    pub final_flags: Vec<Vec<bool>>,
    pub final_values: Vec<Vec<f64>>,
}

/// What a renderer needs of one env: the world (the hand is drawn from it) and the task's
/// bodies.
pub struct RenderView<'a> {
    pub world: &'a World,
    pub bodies: Vec<Drawable>,
}

/// A batch of any task.
pub trait AnyBatch: Send {
    fn task(&self) -> &'static TaskEntry;
    fn num_envs(&self) -> usize;
    fn obs_dim(&self) -> usize;
    fn act_dim(&self) -> usize;
    fn layout(&self) -> &[Term];
    /// Flag keys then value keys, each list in order.
    fn info_keys(&self) -> (Vec<&'static str>, Vec<&'static str>);
    fn time_limit(&self) -> usize;
    /// The resolved config, flat.
    fn config(&self) -> Json;
    fn reset(&mut self, seed: Option<u64>) -> Vec<f32>;
    /// `actions`: `num_envs x act_dim` finite values in [-1, 1].
    fn step(&mut self, actions: &[f32]) -> StepColumns;
    fn task_state(&self, i: usize) -> Vec<(&'static str, Value)>;
    fn render(&self, i: usize) -> RenderView<'_>;
    /// Env 0's observation with every term's values replaced by its layout position + 1
    /// (layout checks).
    fn marker_observation(&self) -> Vec<f32>;
    fn inject_fault(&mut self, i: usize);
    /// Env i's next reset or step panics (tests of panic handling).
    fn inject_panic(&mut self, i: usize);
    /// Reset the envs where `mask` is true (env i reseeded `seed + i` with a seed).
    fn reset_some(&mut self, mask: &[bool], seed: Option<u64>) -> Vec<f32>;
    fn autoreset(&self) -> Autoreset;
    fn set_autoreset(&mut self, mode: Autoreset);
    fn pending_resets(&self) -> Vec<bool>;
    fn set_pending_resets(&mut self, pending: &[bool]);
    /// Every env's time limit, env steps.
    fn set_time_limit(&mut self, limit: usize);
    fn elapsed_steps(&self, i: usize) -> usize;
    fn get_state(&self, i: usize) -> Vec<u8>;
    /// Restore env i's state and return its observation.
    fn set_state(&mut self, i: usize, state: &[u8]) -> Result<Vec<f32>>;
}

const LEAD_FLAGS: [&str; 2] = ["is_success", "physics_error"];

fn columns<I: TaskInfo>(outs: &[super::StepOut<I>]) -> (Vec<Vec<bool>>, Vec<Vec<f64>>) {
    let mut flags = vec![
        outs.iter().map(|o| o.is_success).collect(),
        outs.iter().map(|o| o.physics_error).collect(),
    ];
    flags.extend((0..I::FLAGS.len()).map(|k| outs.iter().map(|o| o.info.flag(k)).collect()));
    let values = (0..I::VALUES.len())
        .map(|k| outs.iter().map(|o| o.info.value(k)).collect())
        .collect();
    (flags, values)
}

fn entry_of<T: Task>() -> &'static TaskEntry {
    TASKS
        .iter()
        .find(|e| e.name == T::NAME)
        .expect("every task is registered")
}

impl<T: Task> AnyBatch for BatchEnv<T> {
    fn task(&self) -> &'static TaskEntry {
        entry_of::<T>()
    }
    fn num_envs(&self) -> usize {
        BatchEnv::num_envs(self)
    }
    fn obs_dim(&self) -> usize {
        BatchEnv::obs_dim(self)
    }
    fn act_dim(&self) -> usize {
        BatchEnv::act_dim(self)
    }
    fn layout(&self) -> &[Term] {
        self.env(0).layout()
    }
    fn info_keys(&self) -> (Vec<&'static str>, Vec<&'static str>) {
        let mut flags = LEAD_FLAGS.to_vec();
        flags.extend_from_slice(T::Info::FLAGS);
        (flags, T::Info::VALUES.to_vec())
    }
    fn time_limit(&self) -> usize {
        self.env(0).time_limit()
    }
    fn config(&self) -> Json {
        self.env(0).config().to_value()
    }
    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        BatchEnv::reset(self, seed)
    }
    fn step(&mut self, actions: &[f32]) -> StepColumns {
        let s = BatchEnv::step(self, actions);
        let (flags, values) = columns(&s.info);
        let (final_flags, final_values) = columns(&s.final_info);
        StepColumns {
            obs: s.obs,
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            final_obs: s.final_obs,
            info_valid: s.info_valid,
            flags,
            values,
            final_flags,
            final_values,
        }
    }
    fn task_state(&self, i: usize) -> Vec<(&'static str, Value)> {
        let e = self.env(i);
        e.task().state(e.cx())
    }
    fn render(&self, i: usize) -> RenderView<'_> {
        let e = self.env(i);
        let mut bodies = e.task().draw(e.cx());
        e.world().draw_extras(&mut bodies);
        RenderView {
            world: e.world(),
            bodies,
        }
    }
    fn marker_observation(&self) -> Vec<f32> {
        self.env(0).marker_observation()
    }
    fn inject_fault(&mut self, i: usize) {
        self.env_mut(i).inject_fault();
    }
    fn inject_panic(&mut self, i: usize) {
        self.env_mut(i).inject_panic();
    }
    fn reset_some(&mut self, mask: &[bool], seed: Option<u64>) -> Vec<f32> {
        BatchEnv::reset_some(self, mask, seed)
    }
    fn autoreset(&self) -> Autoreset {
        BatchEnv::autoreset(self)
    }
    fn set_autoreset(&mut self, mode: Autoreset) {
        BatchEnv::set_autoreset(self, mode)
    }
    fn pending_resets(&self) -> Vec<bool> {
        BatchEnv::pending_resets(self)
    }
    fn set_pending_resets(&mut self, pending: &[bool]) {
        BatchEnv::set_pending_resets(self, pending)
    }
    fn set_time_limit(&mut self, limit: usize) {
        for i in 0..BatchEnv::num_envs(self) {
            self.env_mut(i).set_time_limit(limit);
        }
    }
    fn elapsed_steps(&self, i: usize) -> usize {
        self.env(i).elapsed_steps()
    }
    fn get_state(&self, i: usize) -> Vec<u8> {
        BatchEnv::get_state(self, i)
    }
    fn set_state(&mut self, i: usize, state: &[u8]) -> Result<Vec<f32>> {
        BatchEnv::set_state(self, i, state)
    }
}

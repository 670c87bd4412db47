//! The episode skeleton every task runs in: one world, the driver that turns actions into
//! actuator targets and palm motion, the task's own state, the random generator, and the
//! bookkeeping every task shares (the time limit, physics errors, the action penalty, the
//! layout of the hand's observation terms).

use std::sync::Arc;

use deltahands_core::{Error, Result};
use rand::SeedableRng;
use rand_pcg::Pcg64;

use super::driver::{scrub, Driver};
use super::{ObsWriter, Part, StepOut, Task, TaskConfig, Term};
use crate::world::{Snapshot, World};

/// What a task sees of its env: the config, the world and the driver.
pub struct Cx<P> {
    pub cfg: Arc<TaskConfig<P>>,
    pub world: World,
    pub driver: Driver,
}

/// One world of task `T` with its episode state; the batch is a vector of these.
pub struct TaskEnv<T: Task> {
    cx: Cx<T::Params>,
    task: T,
    base: Snapshot,
    rng: Pcg64,
    steps: usize,
    limit: usize,
    physics_steps: usize,
    layout: Vec<Term>,
}

/// The full observation layout of a config: the hand's terms, the task's public terms,
/// then with `privileged` the fingertips' and the task's privileged terms.
pub fn layout<T: Task>(cfg: &TaskConfig<T::Params>) -> Vec<Term> {
    let task = T::terms(cfg);
    let mut v = Driver::hand_layout(&cfg.hand, T::wrist(cfg));
    v.extend(task.iter().filter(|t| !t.privileged));
    if cfg.common.privileged {
        v.extend(Driver::tips_layout(&cfg.hand));
        v.extend(task.iter().filter(|t| t.privileged));
    }
    v
}

/// Every problem of a config, common part and task's.
pub fn check<T: Task>(cfg: &TaskConfig<T::Params>) -> Result<()> {
    let mut p = Vec::new();
    cfg.check_common(&mut p);
    T::check(cfg, &mut p);
    if p.is_empty() {
        Ok(())
    } else {
        Err(Error::Config(p))
    }
}

/// The time limit of a config in env steps.
pub fn time_limit<T: Task>(cfg: &TaskConfig<T::Params>) -> usize {
    cfg.common
        .max_episode_steps
        .map_or_else(|| T::default_time_limit(cfg), |n| n.get())
}

impl<T: Task> TaskEnv<T> {
    pub fn new(cfg: Arc<TaskConfig<T::Params>>) -> Result<Self> {
        check::<T>(&cfg)?;
        let driver = Driver::new(
            &cfg.hand,
            cfg.common.control.clone(),
            cfg.common.action_mode,
            T::wrist(&cfg),
        )?;
        let (world, task) = T::build(&cfg)?;
        let base = world.snapshot();
        Ok(Self {
            limit: time_limit::<T>(&cfg),
            physics_steps: cfg.common.physics_steps(),
            layout: layout::<T>(&cfg),
            cx: Cx { cfg, world, driver },
            task,
            base,
            rng: Pcg64::seed_from_u64(0),
            steps: 0,
        })
    }

    pub fn config(&self) -> &TaskConfig<T::Params> {
        &self.cx.cfg
    }
    pub fn world(&self) -> &World {
        &self.cx.world
    }
    pub fn task(&self) -> &T {
        &self.task
    }
    /// The config, world and driver, as the task sees them.
    pub fn cx(&self) -> &Cx<T::Params> {
        &self.cx
    }
    pub fn layout(&self) -> &[Term] {
        &self.layout
    }
    pub fn obs_dim(&self) -> usize {
        self.layout.iter().map(|t| t.size).sum()
    }
    pub fn action_dim(&self) -> usize {
        self.cx.driver.dim()
    }
    pub fn time_limit(&self) -> usize {
        self.limit
    }
    /// Env steps since the episode's start.
    pub fn elapsed_steps(&self) -> usize {
        self.steps
    }

    /// Reseed the env's own generator (env i of a batch gets `seed + i`).
    pub fn seed(&mut self, seed: u64) {
        self.rng = Pcg64::seed_from_u64(seed);
    }

    /// The next physics step fails (tests of error handling).
    pub fn inject_fault(&mut self) {
        self.cx.driver.inject_fault();
    }

    pub fn reset(&mut self, obs: &mut [f32]) {
        self.cx.world.restore(&self.base);
        self.task.reset(&mut self.cx, &mut self.rng);
        self.cx.driver.start(&self.cx.world);
        self.steps = 0;
        self.write_obs(obs);
    }

    /// Apply one action (validated: `action_dim` finite values in [-1, 1]).
    pub fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut<T::Info> {
        let dt = self.cx.cfg.common.control_dt;
        let failed = self
            .cx
            .driver
            .step(&mut self.cx.world, action, dt, self.physics_steps);
        self.steps += 1;
        let mut out = StepOut::<T::Info>::default();
        if failed {
            out.truncated = true;
            out.physics_error = true;
            self.write_obs(obs);
            scrub(obs);
            return out;
        }
        let s = self.task.score(&self.cx);
        let a2: f64 = action.iter().map(|a| (*a as f64).powi(2)).sum();
        out.reward = s.reward - self.cx.cfg.common.action_penalty * a2;
        out.is_success = s.success;
        out.terminated = s.terminated;
        out.info = s.info;
        if !out.terminated && self.steps >= self.limit {
            out.truncated = true;
        }
        self.write_obs(obs);
        out
    }

    fn write_obs(&self, obs: &mut [f32]) {
        self.observe(ObsWriter::new(obs, &self.layout));
    }

    /// The observation with every term's values replaced by its layout position + 1,
    /// found by the name its writer gives (see [`ObsWriter::markers`]).
    pub fn marker_observation(&self) -> Vec<f32> {
        let mut obs = vec![0.0; self.obs_dim()];
        self.observe(ObsWriter::markers(&mut obs, &self.layout));
        obs
    }

    fn observe(&self, mut w: ObsWriter) {
        let cx = &self.cx;
        cx.driver.write_hand(&cx.world, &mut w);
        self.task.observe(cx, Part::Public, &mut w);
        if cx.cfg.common.privileged {
            Driver::write_tips(&cx.world, &mut w);
            self.task.observe(cx, Part::Privileged, &mut w);
        }
        w.finish();
    }
}

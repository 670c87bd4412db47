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
    /// The next reset or step panics (tests of panic handling; see [`Self::inject_panic`]).
    panic_next: bool,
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
    // Ranges first: nothing else (the task's own checks included) sees an absurd number.
    let p = super::bounds::problems(&cfg.to_value());
    if !p.is_empty() {
        return Err(Error::Config(p));
    }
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
        // Started on the built world, so that a step before any reset (which the Python
        // envs refuse, but the batch allows) steps a consistent driver instead of panicking.
        let mut driver = driver;
        driver.start(&world);
        Ok(Self {
            limit: time_limit::<T>(&cfg),
            physics_steps: cfg.common.physics_steps(),
            layout: layout::<T>(&cfg),
            cx: Cx { cfg, world, driver },
            task,
            base,
            rng: Pcg64::seed_from_u64(0),
            steps: 0,
            panic_next: false,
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

    /// Change the time limit (env steps) from the next step on.
    pub fn set_time_limit(&mut self, limit: usize) {
        self.limit = limit.max(1);
    }

    /// Everything of this env that changes as it steps, as versioned bytes (see
    /// [`super::state`]).
    pub fn get_state(&self) -> Vec<u8> {
        super::state::encode::<T>(
            &self.cx.cfg,
            &self.cx.world.snapshot(),
            self.cx.driver.state(),
            &self.task,
            &self.rng,
            self.steps,
        )
    }

    /// Restore a state from [`TaskEnv::get_state`] of an env of the same task, hand and
    /// config, and write its observation into `obs`. A state of another env is refused
    /// with an error naming what differs, and this env is left as it was.
    ///
    /// The bytes are untrusted: a state that fails its checksum or its validation (sizes,
    /// handles, finite values within physical bounds, an observation that is finite) is
    /// refused with an argument error on `state`, and this env is left as it was.
    pub fn set_state(&mut self, bytes: &[u8], obs: &mut [f32]) -> Result<()> {
        let refused = |m: String| Error::argument("state", format!("invalid env state: {m}"));
        let p = super::state::decode::<T>(&self.cx.cfg, bytes)?;
        let checked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.cx.world.check_snapshot(&p.world, &self.base)?;
            self.cx.driver.check_state(&p.driver)?;
            self.task.check_state(&p.task)?;
            if self.cx.world.trial_steps(&p.world, 2 * self.physics_steps) {
                Ok(())
            } else {
                Err("its contact graph is malformed".to_string())
            }
        }));
        match checked {
            Ok(Ok(())) => {}
            Ok(Err(m)) => return Err(refused(m)),
            Err(_) => return Err(refused("its broad phase or shapes are malformed".into())),
        }
        let backup = self.get_state();
        let steps = p.steps;
        let applied = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.cx.world.restore(&p.world);
            self.cx.driver.set_state(p.driver);
            self.task = p.task;
            self.rng = p.rng;
            self.steps = steps;
            self.write_obs(obs);
            obs.iter().all(|v| v.is_finite())
        }));
        if applied.unwrap_or(false) {
            return Ok(());
        }
        // Put this env back as it was: its own state decodes (it was just encoded).
        let q =
            super::state::decode::<T>(&self.cx.cfg, &backup).expect("an env's own state decodes");
        self.cx.world.restore(&q.world);
        self.cx.driver.set_state(q.driver);
        self.task = q.task;
        self.rng = q.rng;
        self.steps = q.steps;
        self.write_obs(obs);
        Err(refused("its observation is not finite".into()))
    }

    /// Reseed the env's own generator (env i of a batch gets `seed + i`).
    pub fn seed(&mut self, seed: u64) {
        self.rng = Pcg64::seed_from_u64(seed);
    }

    /// The next physics step fails (tests of error handling).
    pub fn inject_fault(&mut self) {
        self.cx.driver.inject_fault();
    }

    /// The next reset or step panics, as a bug would: the tests of the bindings' panic
    /// handling (`InternalError`) need a panic that nothing valid can cause.
    pub fn inject_panic(&mut self) {
        self.panic_next = true;
    }

    fn injected_panic(&mut self) {
        if std::mem::take(&mut self.panic_next) {
            panic!("injected panic (test hook)");
        }
    }

    pub fn reset(&mut self, obs: &mut [f32]) {
        self.injected_panic();
        self.cx.world.restore(&self.base);
        self.task.reset(&mut self.cx, &mut self.rng);
        self.cx.driver.start(&self.cx.world);
        self.steps = 0;
        self.write_obs(obs);
    }

    /// Apply one action (validated: `action_dim` finite values in [-1, 1]).
    pub fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOut<T::Info> {
        self.injected_panic();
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
        // As Gymnasium's TimeLimit: the last allowed step truncates, termination or not.
        out.truncated = self.steps >= self.limit;
        self.write_obs(obs);
        if !((out.reward as f32).is_finite() && obs.iter().all(|v| v.is_finite())) {
            // A non-finite reward or observation that the physics checks did not catch is
            // a physics error too (the contract: the episode ends with `physics_error`).
            scrub(obs);
            return StepOut::<T::Info> {
                truncated: true,
                physics_error: true,
                ..StepOut::default()
            };
        }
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

//! Many task worlds stepped in parallel with rayon, with Gymnasium's autoreset modes.
//!
//! Env i is seeded `seed + i`; each env owns its random generator and its world, so the
//! results do not depend on how many threads step them. The thread pool is created on
//! first use, and again if the process has forked since (a pool's threads do not survive
//! `fork`).

use std::sync::Arc;

use deltahands_core::{Error, Hand, Result};
use rayon::prelude::*;

use crate::tasks::{StepOut, Task, TaskConfig, TaskEnv};
use crate::World;

/// When an env whose episode ended starts its next one (Gymnasium 1.x's modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Autoreset {
    /// In the step that ends it; the terminal observation and outcome go to `final_obs`
    /// and `final_info`.
    #[default]
    SameStep,
    /// In the env's next step, which ignores its action and returns the first
    /// observation with zero reward.
    NextStep,
    /// Never: the caller resets the ended envs (`reset_some`).
    Disabled,
}

impl Autoreset {
    pub fn parse(s: &str) -> Result<Autoreset> {
        match s {
            "same_step" | "SameStep" => Ok(Autoreset::SameStep),
            "next_step" | "NextStep" => Ok(Autoreset::NextStep),
            "disabled" | "Disabled" => Ok(Autoreset::Disabled),
            _ => Err(Error::argument(
                "autoreset_mode",
                format!("unknown mode `{s}`; allowed: same_step, next_step, disabled"),
            )),
        }
    }
}

/// Results of one batched step; flat, row-major per env.
#[derive(Debug, Clone, Default)]
pub struct BatchStep<I> {
    pub obs: Vec<f32>,
    pub reward: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// Each env's step outcome where `info_valid` (default elsewhere).
    pub info: Vec<StepOut<I>>,
    /// Whose `info` holds a step's outcome: not an env that ended and reset in this step
    /// (same-step mode; its outcome is in `final_info`), nor one that only reset
    /// (next-step mode).
    pub info_valid: Vec<bool>,
    /// Terminal observations of the envs whose episode ended this step in same-step mode,
    /// one row each in env order (the envs where `terminated || truncated`), nothing for
    /// the others: only ended envs are written.
    pub final_obs: Vec<f32>,
    /// Outcome of the terminal step of each env whose episode ended in same-step mode
    /// (default elsewhere).
    pub final_info: Vec<StepOut<I>>,
}

/// One env with the buffers its step writes into, so that parallel steps share nothing.
struct Slot<T: Task> {
    env: TaskEnv<T>,
    obs: Vec<f32>,
    fin: Vec<f32>,
    out: StepOut<T::Info>,
    /// Next-step mode: the episode ended in the last step, so the next one resets.
    pending: bool,
    /// This step only reset the env (next-step mode).
    reset_only: bool,
}

pub struct BatchEnv<T: Task> {
    slots: Vec<Slot<T>>,
    threads: usize,
    pool: Option<(u32, rayon::ThreadPool)>,
    obs_dim: usize,
    act_dim: usize,
    autoreset: Autoreset,
}

impl<T: Task> BatchEnv<T> {
    pub fn new(cfg: TaskConfig<T::Params>, num_envs: usize, threads: usize) -> Result<BatchEnv<T>> {
        if num_envs == 0 {
            return Err(Error::argument("num_envs", "must be >= 1, got 0"));
        }
        if threads == 0 {
            return Err(Error::argument("num_threads", "must be >= 1, got 0"));
        }
        let cfg = Arc::new(cfg);
        let envs = (0..num_envs)
            .map(|_| TaskEnv::<T>::new(cfg.clone()))
            .collect::<Result<Vec<_>>>()?;
        let obs_dim = envs[0].obs_dim();
        let act_dim = envs[0].action_dim();
        let slots = envs
            .into_iter()
            .map(|env| Slot {
                env,
                obs: vec![0.0; obs_dim],
                fin: vec![0.0; obs_dim],
                out: StepOut::default(),
                pending: false,
                reset_only: false,
            })
            .collect();
        Ok(BatchEnv {
            slots,
            threads,
            pool: None,
            obs_dim,
            act_dim,
            autoreset: Autoreset::SameStep,
        })
    }

    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    pub fn env(&self, i: usize) -> &TaskEnv<T> {
        &self.slots[i].env
    }
    pub fn env_mut(&mut self, i: usize) -> &mut TaskEnv<T> {
        &mut self.slots[i].env
    }
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }
    /// Change the autoreset mode; no reset is pending afterwards.
    pub fn set_autoreset(&mut self, mode: Autoreset) {
        self.autoreset = mode;
        for s in &mut self.slots {
            s.pending = false;
        }
    }
    /// Next-step mode: which envs reset in their next step.
    pub fn pending_resets(&self) -> Vec<bool> {
        self.slots.iter().map(|s| s.pending).collect()
    }
    pub fn set_pending_resets(&mut self, pending: &[bool]) {
        for (s, p) in self.slots.iter_mut().zip(pending) {
            s.pending = *p && self.autoreset == Autoreset::NextStep;
        }
    }

    /// Run `f` on every slot, in parallel on the batch's pool. A panic in one env's `f`
    /// is caught there, the other envs finish, and it is raised again on the caller's
    /// thread with the env's index in its message (`env 3: ...`), the lowest index if
    /// several panicked, so the bindings can name it (`InternalError`).
    fn run<F>(&mut self, f: F)
    where
        F: Fn(usize, &mut Slot<T>) + Sync + Send,
    {
        let first: std::sync::Mutex<Option<(usize, String)>> = std::sync::Mutex::new(None);
        let guarded = |i: usize, s: &mut Slot<T>| {
            if let Err(payload) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(i, s)))
            {
                let mut g = first.lock().unwrap_or_else(|e| e.into_inner());
                if g.as_ref().is_none_or(|(j, _)| i < *j) {
                    *g = Some((i, panic_message(payload.as_ref())));
                }
            }
        };
        self.run_unguarded(guarded);
        if let Some((i, message)) = first.into_inner().unwrap_or_else(|e| e.into_inner()) {
            std::panic::resume_unwind(Box::new(format!("env {i}: {message}")));
        }
    }

    fn run_unguarded<F>(&mut self, f: F)
    where
        F: Fn(usize, &mut Slot<T>) + Sync + Send,
    {
        if self.threads == 1 || self.slots.len() == 1 {
            for (i, s) in self.slots.iter_mut().enumerate() {
                f(i, s);
            }
            return;
        }
        let pid = std::process::id();
        if self.pool.as_ref().is_none_or(|(p, _)| *p != pid) {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(self.threads)
                .build()
                .expect("a rayon pool");
            self.pool = Some((pid, pool));
        }
        let (_, pool) = self.pool.as_ref().expect("pool");
        let slots = &mut self.slots;
        pool.install(|| {
            slots.par_iter_mut().enumerate().for_each(|(i, s)| f(i, s));
        });
    }

    fn observations(&self) -> Vec<f32> {
        let mut obs = Vec::with_capacity(self.slots.len() * self.obs_dim);
        for s in &self.slots {
            obs.extend_from_slice(&s.obs);
        }
        obs
    }

    /// Reset every env; with a seed, env i is reseeded `seed + i` first.
    pub fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        let all = vec![true; self.slots.len()];
        self.reset_some(&all, seed)
    }

    /// Reset the envs where `mask` is true (with a seed, env i reseeded `seed + i`
    /// first); the others keep their state. Returns every env's observation.
    pub fn reset_some(&mut self, mask: &[bool], seed: Option<u64>) -> Vec<f32> {
        self.run(|i, s| {
            if mask[i] {
                if let Some(seed) = seed {
                    s.env.seed(seed.wrapping_add(i as u64));
                }
                s.env.reset(&mut s.obs);
                s.pending = false;
            }
        });
        self.observations()
    }

    /// Env i's saved state (see [`TaskEnv::get_state`]).
    pub fn get_state(&self, i: usize) -> Vec<u8> {
        self.slots[i].env.get_state()
    }

    /// Restore env i's state; its observation is the batch's from now on and is returned.
    /// No reset is pending for it afterwards.
    pub fn set_state(&mut self, i: usize, state: &[u8]) -> Result<Vec<f32>> {
        let s = &mut self.slots[i];
        s.env.set_state(state, &mut s.obs)?;
        s.pending = false;
        Ok(s.obs.clone())
    }

    /// Step every env with its row of `actions` (validated by the caller), resetting the
    /// envs whose episode ended as the autoreset mode says.
    pub fn step(&mut self, actions: &[f32]) -> BatchStep<T::Info> {
        let n = self.slots.len();
        let a = self.act_dim;
        let mode = self.autoreset;
        self.run(|i, s| {
            s.reset_only = false;
            if mode == Autoreset::NextStep && s.pending {
                s.env.reset(&mut s.obs);
                s.out = StepOut::default();
                s.pending = false;
                s.reset_only = true;
                return;
            }
            s.out = s.env.step(&actions[i * a..(i + 1) * a], &mut s.obs);
            if s.out.terminated || s.out.truncated {
                match mode {
                    Autoreset::SameStep => {
                        s.fin.copy_from_slice(&s.obs);
                        s.env.reset(&mut s.obs);
                    }
                    Autoreset::NextStep => s.pending = true,
                    Autoreset::Disabled => {}
                }
            }
        });
        let mut b = BatchStep {
            obs: self.observations(),
            reward: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            info: Vec::with_capacity(n),
            info_valid: Vec::with_capacity(n),
            final_obs: Vec::new(),
            final_info: vec![StepOut::default(); n],
        };
        for (i, s) in self.slots.iter().enumerate() {
            let out = s.out;
            let done = out.terminated || out.truncated;
            b.reward.push(out.reward as f32);
            b.terminated.push(out.terminated);
            b.truncated.push(out.truncated);
            if done && mode == Autoreset::SameStep {
                b.final_obs.extend_from_slice(&s.fin);
                b.final_info[i] = out;
                b.info.push(StepOut::default());
                b.info_valid.push(false);
            } else {
                b.info.push(out);
                b.info_valid.push(!s.reset_only);
            }
        }
        b
    }
}

/// The message of a panic's payload (`panic!` gives a `&str` or a `String`).
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}

/// A deformable body's share of its scene's physics: the physics of `world` (a task's
/// [`Task::ceiling_world`] holding a cloth or a cable) with and without its deformable
/// body, as seconds per substep of that body on one thread (the difference of the two,
/// per world and substep).
pub fn deformable_substep_cost(
    hand: Hand,
    world: fn(&Hand) -> Result<World>,
    num_worlds: usize,
    steps_per_control: usize,
    control_steps: usize,
) -> Result<f64> {
    let mut with = (0..num_worlds)
        .map(|_| world(&hand))
        .collect::<Result<Vec<_>>>()?;
    if !with[0].has_deformable() {
        return Err(Error::argument(
            "task",
            "its scene has no deformable body; allowed: the tasks with a cloth or a cable",
        ));
    }
    let mut without = (0..num_worlds)
        .map(|_| world(&hand))
        .collect::<Result<Vec<_>>>()?;
    for w in &mut without {
        w.set_cloth(None);
        w.set_cable(None);
    }
    let time = |worlds: &mut Vec<World>| {
        let t = std::time::Instant::now();
        for _ in 0..control_steps {
            worlds.iter_mut().for_each(|w| w.steps(steps_per_control));
        }
        t.elapsed().as_secs_f64()
    };
    let substeps_before = with[0].deformable_substeps();
    let t_with = time(&mut with);
    let t_without = time(&mut without);
    let substeps = with[0].deformable_substeps() - substeps_before;
    Ok((t_with - t_without).max(0.0) / (num_worlds as f64 * substeps.max(1) as f64))
}

/// Physics-only ceiling of a task's schedule: `num_worlds` worlds built by `world` (a
/// task's [`Task::ceiling_world`]: the held situation) stepped `control_steps` times
/// `steps_per_control` physics steps on `threads` threads, with no task logic. Returns
/// equivalent env steps per second.
pub fn physics_ceiling(
    hand: Hand,
    world: fn(&Hand) -> Result<World>,
    num_worlds: usize,
    threads: usize,
    steps_per_control: usize,
    control_steps: usize,
) -> Result<f64> {
    let mut worlds = (0..num_worlds)
        .map(|_| world(&hand))
        .collect::<Result<Vec<_>>>()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .expect("a rayon pool");
    let t = std::time::Instant::now();
    pool.install(|| {
        for _ in 0..control_steps {
            worlds
                .par_iter_mut()
                .for_each(|w| w.steps(steps_per_control));
        }
    });
    Ok((num_worlds * control_steps) as f64 / t.elapsed().as_secs_f64())
}

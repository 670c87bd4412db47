//! Many task worlds stepped in parallel with rayon, with same-step autoreset.
//!
//! Env i is seeded `seed + i`; each env owns its random generator and its world, so the
//! results do not depend on how many threads step them. The thread pool is created on
//! first use, and again if the process has forked since (a pool's threads do not survive
//! `fork`).

use std::sync::Arc;

use deltahands_core::{Error, Result};
use rayon::prelude::*;

use crate::tasks::{StepOut, Task};

/// Results of one batched step; flat, row-major per env.
#[derive(Debug, Clone, Default)]
pub struct BatchStep<I> {
    pub obs: Vec<f32>,
    pub reward: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub info: Vec<I>,
    /// Terminal observation of each env whose episode ended this step (zeros elsewhere).
    pub final_obs: Vec<f32>,
    /// Info of the terminal step of each env whose episode ended (default elsewhere).
    pub final_info: Vec<I>,
}

/// One env with the buffers its step writes into, so that parallel steps share nothing.
struct Slot<E: Task> {
    env: E,
    obs: Vec<f32>,
    fin: Vec<f32>,
    out: StepOut<E::Info>,
}

pub struct BatchEnv<E: Task> {
    slots: Vec<Slot<E>>,
    threads: usize,
    pool: Option<(u32, rayon::ThreadPool)>,
    obs_dim: usize,
    act_dim: usize,
}

impl<E: Task> BatchEnv<E> {
    pub fn new(cfg: E::Config, num_envs: usize, threads: usize) -> Result<BatchEnv<E>> {
        if num_envs == 0 {
            return Err(Error::argument("num_envs", "must be >= 1, got 0"));
        }
        if threads == 0 {
            return Err(Error::argument("num_threads", "must be >= 1, got 0"));
        }
        let cfg = Arc::new(cfg);
        let envs = (0..num_envs)
            .map(|_| E::new(cfg.clone()))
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
            })
            .collect();
        Ok(BatchEnv {
            slots,
            threads,
            pool: None,
            obs_dim,
            act_dim,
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
    pub fn threads(&self) -> usize {
        self.threads
    }
    pub fn env(&self, i: usize) -> &E {
        &self.slots[i].env
    }
    pub fn env_mut(&mut self, i: usize) -> &mut E {
        &mut self.slots[i].env
    }

    fn run<F>(&mut self, f: F)
    where
        F: Fn(usize, &mut Slot<E>) + Sync + Send,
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

    /// Reset every env; with a seed, env i is reseeded `seed + i` first.
    pub fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        self.run(|i, s| {
            if let Some(seed) = seed {
                s.env.seed(seed.wrapping_add(i as u64));
            }
            s.env.reset(&mut s.obs);
        });
        let mut obs = Vec::with_capacity(self.slots.len() * self.obs_dim);
        for s in &self.slots {
            obs.extend_from_slice(&s.obs);
        }
        obs
    }

    /// Step every env with its row of `actions` (validated by the caller), resetting the
    /// envs whose episode ended in the same step.
    pub fn step(&mut self, actions: &[f32]) -> BatchStep<E::Info> {
        let n = self.slots.len();
        let (d, a) = (self.obs_dim, self.act_dim);
        self.run(|i, s| {
            s.out = s.env.step(&actions[i * a..(i + 1) * a], &mut s.obs);
            if s.out.terminated || s.out.truncated {
                s.fin.copy_from_slice(&s.obs);
                s.env.reset(&mut s.obs);
            }
        });
        let mut b = BatchStep {
            obs: Vec::with_capacity(n * d),
            reward: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            info: Vec::with_capacity(n),
            final_obs: vec![0.0; n * d],
            final_info: vec![E::Info::default(); n],
        };
        for (i, s) in self.slots.iter().enumerate() {
            let out = s.out;
            b.obs.extend_from_slice(&s.obs);
            b.reward.push(out.reward as f32);
            b.terminated.push(out.terminated);
            b.truncated.push(out.truncated);
            if out.terminated || out.truncated {
                b.final_obs[i * d..(i + 1) * d].copy_from_slice(&s.fin);
                b.final_info[i] = out.info;
                b.info.push(E::Info::default());
            } else {
                b.info.push(out.info);
            }
        }
        b
    }
}

/// The scenes whose physics-only ceiling can be measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CeilingScene {
    /// The hand pinching a cube lifted off the table (as the `cube` criterion bench).
    Cube,
    /// The hand pinching the cap on its thread (the cap task's grasp).
    Cap,
    /// The default cloth flat on the table, the four fingertips pressing on it (the cloth
    /// task before a pinch).
    Cloth,
}

/// One world of `scene` in its held state, ready to be stepped.
pub fn ceiling_world(hand: &deltahands_core::Hand, scene: CeilingScene) -> Result<crate::World> {
    use crate::scenes::{cube_world, pinch_and_lift, CubeSpec};
    Ok(match scene {
        CeilingScene::Cube => {
            let mut w = cube_world(hand.clone(), CubeSpec::default(), Default::default())?;
            pinch_and_lift(&mut w, CubeSpec::default(), 0.01);
            w
        }
        CeilingScene::Cap => {
            use crate::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
            use crate::scenes::{cap_on_bottle, CapSpec, SQUEEZE};
            use crate::thread::ThreadSpec;
            let cap = CapSpec::default();
            let scene = cap_on_bottle(cap, ThreadSpec::new(0, 1, [0.0; 3], [0.0; 3]));
            let mut w = crate::World::new(hand.clone(), &scene, Default::default())?;
            w.place_palm(palm_down_at(hand, [0.0, 0.0], cap.cap_centre_z()));
            let r = hand.spec().tip.radius;
            let z = grasp_height(hand);
            let pinch = actuators_for_tips(hand, &ring(hand, cap.radius + r - SQUEEZE, z));
            w.set_actuator_targets(&pinch);
            w.steps((0.8 / w.params().schedule.dt) as usize);
            w
        }
        CeilingScene::Cloth => {
            use crate::cloth::{Cloth, ClothSpec};
            use crate::grasp::{actuators_for_tips, grasp_height, palm_down_at, ring};
            let scene = crate::scene::SceneSpec {
                table: Some(Default::default()),
                objects: Vec::new(),
                thread: None,
            };
            let mut w = crate::World::new(hand.clone(), &scene, Default::default())?;
            let r = hand.spec().tip.radius;
            w.place_palm(palm_down_at(hand, [0.0, 0.0], r - 0.0003));
            let spec = ClothSpec::default();
            let centre = nalgebra::Vector3::new(0.0, 0.0, 0.5 * spec.thickness);
            w.set_cloth(Some(Cloth::new(spec, centre, 0.0)));
            let z = grasp_height(hand);
            w.place_actuators(&actuators_for_tips(hand, &ring(hand, 0.035, z)));
            w.steps((0.5 / w.params().schedule.dt) as usize);
            w
        }
    })
}

/// The cloth's share of the cloth scene's physics: the [`physics_ceiling`] of
/// [`CeilingScene::Cloth`] with and without its cloth, as seconds per cloth substep on one
/// thread (the difference of the two, per world and substep).
pub fn cloth_substep_cost(
    hand: deltahands_core::Hand,
    num_worlds: usize,
    steps_per_control: usize,
    control_steps: usize,
) -> Result<f64> {
    let mut with = (0..num_worlds)
        .map(|_| ceiling_world(&hand, CeilingScene::Cloth))
        .collect::<Result<Vec<_>>>()?;
    let mut without = (0..num_worlds)
        .map(|_| ceiling_world(&hand, CeilingScene::Cloth))
        .collect::<Result<Vec<_>>>()?;
    for w in &mut without {
        w.set_cloth(None);
    }
    let time = |worlds: &mut Vec<crate::World>| {
        let t = std::time::Instant::now();
        for _ in 0..control_steps {
            worlds.iter_mut().for_each(|w| w.steps(steps_per_control));
        }
        t.elapsed().as_secs_f64()
    };
    let substeps_before = with[0].cloth().map_or(0, |c| c.substeps);
    let t_with = time(&mut with);
    let t_without = time(&mut without);
    let substeps = with[0].cloth().map_or(0, |c| c.substeps) - substeps_before;
    Ok((t_with - t_without).max(0.0) / (num_worlds as f64 * substeps.max(1) as f64))
}

/// Physics-only ceiling of a task's schedule: `num_worlds` worlds of `scene` in their
/// held state stepped `control_steps` times `steps_per_control` physics steps on
/// `threads` threads, with no task logic. Returns equivalent env steps per second.
pub fn physics_ceiling(
    hand: deltahands_core::Hand,
    scene: CeilingScene,
    num_worlds: usize,
    threads: usize,
    steps_per_control: usize,
    control_steps: usize,
) -> Result<f64> {
    let mut worlds = (0..num_worlds)
        .map(|_| ceiling_world(&hand, scene))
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

"""Env throughput: ``python -m deltahands.throughput [--task NAME] [--quick]``.

For 1, 16, 64 and 256 envs on 1 thread and on all threads, the task's env steps/s with
uniform random actions (absolute targets: the worst case), policy-like actions (delta mode,
Gaussian with std exp(-1), what a fresh PPO policy of the shipped configs sends) and holding
the object (the cube held still in its reset grasp; the cap pinched by the closed fingers:
the situation of the ceiling's scene; the cloth pressed by the lowered fingertips), beside the physics-only ceiling of the same schedule (worlds of that
held scene stepped with no task logic);
then PPO's steps/s with this env against the same PPO on a zero-cost env of equal spaces.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

from . import _native, tasks
from .hands import resolve_hand


def env_rate(num_envs: int, threads: int, seconds: float = 2.0, hand: str = "paper-9", actions: str = "random", task: str = "cube") -> float:
    """Env steps/s with `actions="random"` (uniform in [-1, 1], absolute targets: the worst
    case, fingers jumping every step), `"policy"` (what a fresh PPO policy of the shipped
    configs sends: delta actions, Gaussian with std exp(-1)), or `"hold"` (the object held as
    in the physics-only ceiling's scene: the cube in its reset grasp, the cap pinched)."""
    mode = "delta" if actions == "policy" else "absolute"
    entry = tasks.get(task)
    env = gym.make_vec(entry.id, num_envs=num_envs, vectorization_mode="vector_entry_point", hand=hand, num_threads=threads, action_mode=mode)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    hold = entry.hold(env)
    if actions == "policy":
        acts = [np.clip(rng.normal(0, np.exp(-1), env.action_space.shape), -1, 1).astype(np.float32) for _ in range(16)]
    else:
        acts = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(16)]
    n, t0, k = 0, time.perf_counter(), 0
    while time.perf_counter() - t0 < seconds:
        obs, *_ = env.step(hold(obs) if actions == "hold" else acts[k % 16])
        n += num_envs
        k += 1
    return n / (time.perf_counter() - t0)


def ceiling(num_envs: int, threads: int, hand: str = "paper-9", task: str = "cube") -> float:
    steps = max(20, int(4000 / num_envs))
    return _native.physics_ceiling(resolve_hand(hand), num_envs, threads, steps, task=task)


def ppo_rates(num_envs: int = 64, timesteps: int = 40_000, task: str = "cube"):
    """(env steps/s of PPO on the task's env, on a zero-cost env of equal spaces)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

    from .sb3 import make_vec_env

    torch.set_num_threads(1)
    real = make_vec_env(tasks.get(task).id, num_envs=num_envs, seed=0)

    class Free(VecEnv):
        def __init__(self, like):
            super().__init__(like.num_envs, like.observation_space, like.action_space)
            self._obs = np.zeros((like.num_envs,) + like.observation_space.shape, np.float32)

        def reset(self):
            return self._obs.copy()

        def step_async(self, actions):
            pass

        def step_wait(self):
            return self._obs.copy(), np.zeros(self.num_envs, np.float32), np.zeros(self.num_envs, bool), [{} for _ in range(self.num_envs)]

        def close(self):
            pass

        def get_attr(self, name, indices=None):
            return [None] * self.num_envs

        def set_attr(self, name, value, indices=None):
            pass

        def env_method(self, name, *a, indices=None, **k):
            return [None] * self.num_envs

        def env_is_wrapped(self, cls, indices=None):
            return [False] * self.num_envs

    from .train import load_config

    ppo = load_config(task=task)["ppo"]  # the task's shipped PPO settings
    out = []
    for venv in (real, Free(real)):
        model = PPO("MlpPolicy", venv, device="cpu", seed=0, **ppo)
        t = time.perf_counter()
        model.learn(timesteps)
        out.append(model.num_timesteps / (time.perf_counter() - t))
    return tuple(out)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m deltahands.throughput")
    p.add_argument("--task", default="cube", choices=tasks.names(), help="the task (default cube)")
    p.add_argument("--quick", action="store_true", help="shorter runs (CI)")
    p.add_argument("--no-ppo", action="store_true", help="skip the PPO comparison")
    args = p.parse_args(argv)
    cores = os.cpu_count() or 1
    secs = 0.5 if args.quick else 3.0
    task = args.task
    print(f"machine: {platform.processor() or platform.machine()}, {cores} cores; {task} task, paper-9 hand, 20 Hz (5 x 10 ms physics steps)")
    print(f"{'envs':>5} {'threads':>7} {'random actions':>15} {'policy-like':>12} {'holding the ' + task:>17} {'physics ceiling':>16} {'share (hold)':>13}")
    for n in (1, 16, 64, 256):
        for th in sorted({1, cores}):
            r = env_rate(n, th, secs, task=task)
            pl = env_rate(n, th, secs, actions="policy", task=task)
            h = env_rate(n, th, secs, actions="hold", task=task)
            c = ceiling(n, th, task=task)
            print(f"{n:>5} {th:>7} {r:>15.0f} {pl:>12.0f} {h:>17.0f} {c:>16.0f} {h / c:>13.0%}")
    if task == "cloth":
        cost = _native.cloth_substep_cost(resolve_hand("paper-9"), 16, 50 if args.quick else 200)
        print(f"cloth: {cost * 1e6:.1f} us per substep of one 20 x 20 cloth on one thread (2.5 ms substeps, 20 per env step: {cost * 20 * 1e3:.2f} ms of cloth per env step)")
    if not args.no_ppo:
        ppo, free = ppo_rates(64, 8_192 if args.quick else 65_536, task=task)
        env_share = (1 / ppo - 1 / free) / (1 / ppo)
        print(f"PPO (shipped {task} config, 64 envs, torch 1 thread): {ppo:.0f} env steps/s with the {task} env, {free:.0f} with a zero-cost env of equal spaces; the env's share of PPO wall time: {env_share:.0%}")


if __name__ == "__main__":
    main()

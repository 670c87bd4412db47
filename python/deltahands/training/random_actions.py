"""The benchmark's training-free measure: how many random action sequences reach a task's
useful contact state (in the spirit of the paper's random grasp search)."""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import UsefulStateUnavailable


def random_action_measure(
    env_id: str, env_kwargs: dict, samples: int = 256, sequence: int = 2, hold_steps: int = 30, seed: int = 0
) -> dict:
    """Training-free: the fraction of `samples` random action sequences (`sequence` actions
    drawn uniformly in the action box, absolute targets, each held for `hold_steps` env
    steps, from the task's start state) that end in the task's useful contact state
    (the task's `TaskEntry.useful_state`). An episode that ends before the sequence does counts as a failure.
    Returns counts, the fraction with a 95% Wilson interval, and the state's description."""
    import gymnasium as gym

    from .. import tasks

    entry = tasks.get(env_id)
    if entry.useful_state is None:
        return {"available": False, "reason": f"no useful-state test for {entry.name} (its TaskEntry.useful_state)"}
    desc, test = entry.useful_state
    kw = dict(env_kwargs)
    kw["action_mode"] = "absolute"
    # Same-step: an env's ended episode is counted at its end (`alive`), as the measure was defined.
    kw["autoreset_mode"] = "same_step"
    venv = gym.make_vec(env_id, num_envs=int(samples), vectorization_mode="vector_entry_point", **kw)
    try:
        obs, _ = venv.reset(seed=int(seed))
        rng = np.random.default_rng(int(seed))
        alive = np.ones(venv.num_envs, bool)
        shape = venv.action_space.shape
        info = {}
        t0 = time.perf_counter()
        for _ in range(int(sequence)):
            a = rng.uniform(-1.0, 1.0, shape).astype(np.float32)
            for _ in range(int(hold_steps)):
                obs, _, term, trunc, info = venv.step(a)
                alive &= ~(term | trunc)
        try:
            ok = alive & test(venv, obs, info)
        except UsefulStateUnavailable as e:
            return {"available": False, "reason": f"{env_id}: {e}", "state": desc}
        k, n = int(ok.sum()), int(venv.num_envs)
        lo, hi = wilson(k, n)
        return {
            "available": True,
            "state": desc,
            "useful": k,
            "samples": n,
            "fraction": k / n,
            "ci95": [lo, hi],
            "episodes_ended": int((~alive).sum()),
            "sequence": int(sequence),
            "hold_steps": int(hold_steps),
            "seed": int(seed),
            "action_dim": int(shape[1]),
            "env_steps": int(sequence) * int(hold_steps) * n,
            "wall_time_s": time.perf_counter() - t0,
        }
    finally:
        venv.close()


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion k / n."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))

"""The speed figures of one task, as one line of JSON, through the public API only.

    python path/to/bench_probe.py --task cube --seconds 3

It imports `deltahands` and `gymnasium` as installed and nothing of this file's package
(no relative imports), so `python -m deltahands.tools.throughput --baseline REV` runs this same
file under another commit's build: both sides measure the same way even when that commit's
own bench differs. Figures, env steps/s: 64 envs on all threads and on one thread with
uniform random actions (absolute targets) and policy-like ones (delta mode, Gaussian with
std exp(-1)); the single env through `gymnasium.make` with random actions; the Python
overhead of that single env's step (below); the physics-only ceiling of 64 worlds where the
build has it.

The overhead, us per step: the same seeded episodes with the same actions stepped through
`gymnasium.make` (its wrappers and the env's Python) and through the native call beneath it
(the batch of one env's `step_one` where the build has it, else its `step`), in alternating
blocks; the difference of the two times per step, the median over the blocks. Both do the
same physics (the envs are deterministic), so what is left is everything above that call.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def vector_rate(env_id: str, num_envs: int, threads: int, seconds: float, actions: str) -> float:
    import gymnasium as gym

    mode = "delta" if actions == "policy" else "absolute"
    env = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        hand="paper-9",
        num_threads=threads,
        action_mode=mode,
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    shape = env.action_space.shape
    if actions == "policy":
        acts = [np.clip(rng.normal(0, np.exp(-1), shape), -1, 1).astype(np.float32) for _ in range(16)]
    else:
        acts = [rng.uniform(-1, 1, shape).astype(np.float32) for _ in range(16)]
    for k in range(3):  # warm-up: first steps allocate
        env.step(acts[k])
    n, k, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(acts[k % 16])
        n += num_envs
        k += 1
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate


def single_rate(env_id: str, seconds: float) -> float:
    import gymnasium as gym

    env = gym.make(env_id, hand="paper-9")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(16)]
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(acts[n % 16])
        n += 1
        if term or trunc:
            env.reset()
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate


def python_overhead(env_id: str, seconds: float, block: int = 40) -> tuple[float, float]:
    """(overhead us per step, native batch-of-one step us): see the module's docstring."""
    import gymnasium as gym

    env = gym.make(env_id, hand="paper-9", action_mode="delta")
    raw = gym.make(env_id, hand="paper-9", action_mode="delta").unwrapped._batch
    rng = np.random.default_rng(0)
    diffs, natives = [], []
    t_end = time.perf_counter() + seconds
    b = 0
    while time.perf_counter() < t_end or len(diffs) < 5:
        acts = np.clip(rng.normal(0.0, np.exp(-1.0), (block,) + env.action_space.shape), -1, 1).astype(np.float32)
        env.reset(seed=b)
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        t_gym = time.perf_counter() - t0
        raw.reset(b)
        t0 = time.perf_counter()
        if hasattr(raw, "step_one"):
            for a in acts:
                raw.step_one(a)
        else:
            for a in acts:
                raw.step(a[None, :])
        t_raw = time.perf_counter() - t0
        diffs.append((t_gym - t_raw) / block * 1e6)
        natives.append(t_raw / block * 1e6)
        b += 1
    env.close()
    return float(np.median(diffs)), float(np.median(natives))


def probe(task: str, seconds: float) -> dict:
    import deltahands
    from deltahands import _native, tasks

    env_id = tasks.get(task).id
    cores = os.cpu_count() or 1
    out = {
        "task": task,
        "deltahands": os.path.dirname(os.path.abspath(deltahands.__file__)),
        "cores": cores,
        "random_64": vector_rate(env_id, 64, cores, seconds, "random"),
        "policy_64": vector_rate(env_id, 64, cores, seconds, "policy"),
        "random_64_one_thread": vector_rate(env_id, 64, 1, seconds, "random"),
        "single_gym_make": single_rate(env_id, seconds),
    }
    out["python_overhead_us"], out["single_native_us"] = python_overhead(env_id, seconds)
    if hasattr(_native, "physics_ceiling"):
        steps = 60
        out["ceiling_64"] = _native.physics_ceiling(deltahands.HandSpec.preset("paper-9"), 64, cores, steps, task=task)
    out["scaling"] = out["random_64"] / out["random_64_one_thread"]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", required=True, help="a task name of deltahands.tasks")
    p.add_argument("--seconds", type=float, default=3.0, help="per figure (default 3)")
    a = p.parse_args(argv)
    print(json.dumps(probe(a.task, a.seconds)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

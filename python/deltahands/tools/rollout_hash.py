"""Hash rollouts of every task through the public API, for bit-identity across refactors.

    python -m deltahands.tools.rollout_hash [--json OUT]

It imports nothing of this package but its registration (like bench_probe), so the same
file hashes any commit's build. The vector envs run in same-step autoreset mode, the
default before 2026-12-24, so that hashes of builds from before and after compare.
For each task x hand (paper-9, paper-5) x kind (single via gym.make, vector via make_vec
with 4 envs): 150 steps of seeded random actions, with the autoresets of the env and one
explicit reseeded reset at step 75; hashes obs, rewards, terminated, truncated and infos.
"""

import hashlib
import json
import sys

import gymnasium as gym
import numpy as np

import deltahands  # noqa: F401 registers


def feed(h, x, key=""):
    h.update(key.encode())
    if isinstance(x, dict):
        for k in sorted(x):
            feed(h, x[k], f"{key}/{k}")
    elif isinstance(x, (list, tuple)):
        h.update(b"[%d" % len(x))
        for i, v in enumerate(x):
            feed(h, v, f"{key}[{i}]")
    elif isinstance(x, np.ndarray) and x.dtype == object:
        for i, v in enumerate(x):
            feed(h, v, f"{key}[{i}]")
    elif x is None:
        h.update(b"None")
    else:
        a = np.asarray(x)
        h.update(str(a.dtype).encode() + str(a.shape).encode() + np.ascontiguousarray(a).tobytes())


IDS = {
    "cube": "DeltaHands/CubeReposition-v0",
    "cap": "DeltaHands/CapTwist-v0",
    "cloth": "DeltaHands/ClothFold-v0",
    "cable": "DeltaHands/CableArrange-v0",
}


def single(tid, hand, steps=150):
    h = hashlib.sha256()
    env = gym.make(tid, hand=hand)
    rng = np.random.default_rng(7)
    obs, info = env.reset(seed=11)
    feed(h, (obs, info))
    for t in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        feed(h, (obs, r, term, trunc, info), f"s{t}")
        if t == 75:
            obs, info = env.reset(seed=12)
            feed(h, (obs, info), "reset75")
        elif term or trunc:
            obs, info = env.reset()
            feed(h, (obs, info), f"r{t}")
    env.close()
    return h.hexdigest()


def vector(tid, hand, steps=150, n=4):
    h = hashlib.sha256()
    env = gym.make_vec(tid, num_envs=n, hand=hand, num_threads=2, autoreset_mode="same_step")  # the base default
    rng = np.random.default_rng(7)
    obs, info = env.reset(seed=11)
    feed(h, (obs, info))
    for t in range(steps):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        feed(h, (obs, r, term, trunc, info), f"s{t}")
        if t == 75:
            obs, info = env.reset(seed=12)
            feed(h, (obs, info), "reset75")
    env.close()
    return h.hexdigest()


if __name__ == "__main__":
    out = {}
    for task, tid in IDS.items():
        for hand in ("paper-9", "paper-5"):
            for kind, f in (("single", single), ("vector", vector)):
                k = f"{task}/{hand}/{kind}"
                out[k] = f(tid, hand)
                print(k, out[k], flush=True)
    if "--json" in sys.argv:
        json.dump(out, open(sys.argv[sys.argv.index("--json") + 1], "w"), indent=1)

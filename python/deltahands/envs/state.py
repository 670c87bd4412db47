"""The env state API with Gymnasium's `TimeLimit` kept right.

`TimeLimit` (which `gymnasium.make` puts around every env) counts an episode's steps itself
and restarts at every reset. An episode restored from a state that had taken `k` steps
would otherwise get the whole limit again. Two ways restore it with the count right:

- `env.reset(options={"state": s})` on the `gymnasium.make` stack: the env finds the
  `TimeLimit` whose reset is calling it and sets that wrapper's count to `k`;
- `deltahands.envs.set_state(env, s)` mid-episode: it walks the wrapper stack down to the
  `TimeLimit` and the env.

Either way the restored episode is truncated after the limit minus `k` more steps, as the
original would have been. `env.unwrapped.set_state(s)` alone restores the env but leaves a
`TimeLimit` above it counting from where it was.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np


def calling_time_limit(env) -> gym.wrappers.TimeLimit | None:
    """The `TimeLimit` wrapper of `env` whose `reset` is on the call stack, if any."""
    f = sys._getframe(1)
    for _ in range(16):
        if f is None:
            return None
        w = f.f_locals.get("self")
        if isinstance(w, gym.wrappers.TimeLimit) and w.unwrapped is env:
            return w
        f = f.f_back
    return None


def _time_limit_below(env) -> gym.wrappers.TimeLimit | None:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            return env
        env = env.env
    return None


def get_state(env) -> bytes:
    """The state of a DeltaHands env, wrapped or not (see `DeltaHandsEnv.get_state`)."""
    return env.unwrapped.get_state()


def set_state(env, state: bytes) -> np.ndarray:
    """Restore a state into a DeltaHands env, wrapped or not, mid-episode; a `TimeLimit`
    in its wrapper stack counts the restored episode's steps. Returns the observation."""
    obs = env.unwrapped.set_state(state)
    tl = _time_limit_below(env)
    if tl is not None:
        tl._elapsed_steps = env.unwrapped.elapsed_steps
    return obs

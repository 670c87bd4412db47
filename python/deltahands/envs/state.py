"""The env state API, wrapped or not.

The time limit is the env's own (Rust counts an episode's steps and truncates), so a state
carries the steps its episode has taken: an episode restored from a state that had taken
`k` steps, by `env.reset(options={"state": s})`, `env.unwrapped.set_state(s)` or
`deltahands.envs.set_state(env, s)`, is truncated after the limit minus `k` more steps, as
the original would have been. `gymnasium.make` adds no `TimeLimit` wrapper (the ids are
registered without one); a `TimeLimit` a user adds counts for itself, and
`deltahands.envs.set_state` sets its count too.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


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

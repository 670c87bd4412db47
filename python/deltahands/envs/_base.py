"""The Gymnasium classes every DeltaHands task shares: a single env (the batch with one
world) and a native vector env over the Rust batch. A task module supplies its docstring
and its registry entry (`deltahands.tasks.TaskEntry`); the arguments, stepping, autoreset,
info and rendering logic live here once."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from .. import _native
from ..errors import ArgumentError
from ._common import as_actions, check_num_envs, check_num_threads, check_render_mode, reject_unknown, resolve_hand

COMMON = ("num_threads", "render_mode")
#: The single env's own time limit when none is given: none. Through `gymnasium.make` the
#: time limit is Gymnasium's `TimeLimit` wrapper (the registered default, or make's
#: `max_episode_steps=`), which a limit of the env's own would silently cap.
NO_LIMIT = 2**31 - 1


class _Renders:
    """`render()` through the software renderer, created on first use."""

    _renderer = None

    def _frame(self, i: int) -> np.ndarray:
        if self._renderer is None:
            from ..render import Renderer

            self._renderer = Renderer(**self._camera)
        return self._renderer.render(self._batch.render_state(i))


class _Task:
    """What a task module defines: the class attribute `TASK`, its registry entry
    (`deltahands.tasks.TaskEntry`). The arguments, their defaults (from the Rust task
    config) and the native batch come from there."""

    TASK: ClassVar[Any]
    #: Camera of the renderer (`Renderer` keyword arguments).
    _camera: ClassVar[dict[str, Any]] = {}

    def _build(self, num_envs, kwargs):
        entry = type(self).TASK
        defaults = entry.defaults()
        unknown = {k: v for k, v in kwargs.items() if k not in defaults and k not in COMMON}
        reject_unknown(unknown, tuple(defaults) + COMMON + (("num_envs",) if isinstance(self, VectorEnv) else ()))
        self.render_mode = check_render_mode(kwargs.get("render_mode"))
        threads = check_num_threads(kwargs.get("num_threads"), num_envs)
        spec = resolve_hand(kwargs.get("hand", defaults["hand"]))
        task_config = kwargs.get("task_config")
        if task_config is not None and not isinstance(task_config, dict):
            raise ArgumentError(f"argument `task_config`: expected a dict of config fields (see deltahands.tasks.default_config({entry.name!r})), got {type(task_config).__name__}")
        # Only the arguments given go to Rust: the defaults are Rust's.
        args = {k: v for k, v in kwargs.items() if k in defaults and k not in ("hand", "task_config")}
        self._batch = _native.make_batch(entry.native_name, spec, num_envs, threads, args or None, task_config)
        self.hand = spec
        self.num_threads = threads
        self.observation_layout = self._batch.observation_layout
        self.info_keys = tuple(self._batch.info_keys)
        limit = self._batch.max_episode_steps
        self.max_episode_steps = None if limit >= NO_LIMIT else limit
        cfg = self._batch.config
        self._kwargs = {"hand": spec, **{k: cfg[k] for k in defaults if k not in ("hand", "task_config")}, "task_config": task_config}
        return threads

    @property
    def config(self) -> dict:
        """The task config this env runs (every field, resolved; see
        `deltahands.tasks.default_config`)."""
        return self._batch.config


class DeltaHandsEnv(_Renders, _Task, gym.Env):
    """One world of a task (the batch with one env)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, **kwargs):
        # See NO_LIMIT: the time limit is the TimeLimit wrapper's unless given here.
        tc = kwargs.get("task_config")
        if isinstance(tc, dict) and "max_episode_steps" in tc and tc["max_episode_steps"] is None:
            kwargs["task_config"] = {k: v for k, v in tc.items() if k != "max_episode_steps"}
            tc = kwargs["task_config"]
        if kwargs.get("max_episode_steps") is None and "max_episode_steps" not in (tc if isinstance(tc, dict) else {}):
            kwargs["max_episode_steps"] = NO_LIMIT
        self._build(1, kwargs)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self._batch.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self._batch.act_dim,), np.float32)
        self._pending = None
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        # The batch resets an ended episode in the step that ends it (same-step
        # autoreset); an unseeded reset right after returns that episode's first
        # observation instead of drawing another one.
        pending, self._pending = self._pending, None
        if seed is None and pending is not None:
            return pending, {}
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        obs = self._batch.reset(seed)
        return obs[0], {}

    def step(self, action):
        a = as_actions(action, self.action_space.shape)[None, :]
        obs, rew, term, trunc, final_obs, info, final_info = self._batch.step(a)
        done = bool(term[0] or trunc[0])
        src = final_info if done else info
        out = {k: src[k][0].item() for k in self.info_keys}
        self._pending = obs[0] if done else None
        o = final_obs[0] if done else obs[0]
        return o, float(rew[0]), bool(term[0]), bool(trunc[0]), out

    def task_state(self) -> dict:
        """The task's state for scripted policies (see the task's docstring)."""
        return self._batch.task_state(0)

    def render(self):
        """With `render_mode="rgb_array"`: a 480 x 480 RGB image of the scene."""
        if self.render_mode != "rgb_array":
            return None
        return self._frame(0)

    def inject_fault(self):
        """Make the next step fail (for tests of physics-error handling)."""
        self._batch.inject_fault(0)


class DeltaHandsVectorEnv(_Renders, _Task, VectorEnv):
    """Many worlds of a task stepped in parallel in Rust, same-step autoreset."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, **kwargs):
        self.num_envs = check_num_envs(num_envs)
        self._build(self.num_envs, kwargs)
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (self._batch.obs_dim,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self._batch.act_dim,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._seeded = False

    def reset(self, *, seed=None, options=None) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, (list, tuple)):
            raise ArgumentError("argument `seed`: pass one integer; env i is seeded seed + i")
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        return self._batch.reset(seed), {}

    def step(self, actions):
        a = as_actions(actions, self.action_space.shape)
        obs, rew, term, trunc, final_obs, info, final_info = self._batch.step(a)
        done = term | trunc
        infos: dict[str, Any] = {}
        live = ~done
        if live.any():
            for k in self.info_keys:
                infos[k] = np.where(live, info[k], np.zeros_like(info[k]))
                infos[f"_{k}"] = live.copy()
        if done.any():
            fo = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                fo[i] = final_obs[i]
            infos["final_obs"] = fo
            infos["_final_obs"] = done.copy()
            infos["final_info"] = {}
            for k in self.info_keys:
                infos["final_info"][k] = np.where(done, final_info[k], np.zeros_like(final_info[k]))
                infos["final_info"][f"_{k}"] = done.copy()
            infos["_final_info"] = done.copy()
        return obs, rew.astype(np.float64), term, trunc, infos

    def task_state(self, i: int) -> dict:
        """The task's state of env i for scripted policies (see the task's docstring)."""
        return self._batch.task_state(i)

    def render(self):
        """With `render_mode="rgb_array"`: a tuple of 480 x 480 RGB images, one per env."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._frame(i) for i in range(self.num_envs))

    def inject_fault(self, i: int):
        """Make env i's next step fail (for tests of physics-error handling)."""
        self._batch.inject_fault(i)

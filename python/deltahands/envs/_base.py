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
from ..errors import ArgumentError, ClosedEnvironmentError
from ._common import (
    as_actions,
    check_num_envs,
    check_num_threads,
    check_render_mode,
    check_seed,
    reject_unknown,
    resolve_hand,
)

COMMON = ("num_threads", "render_mode")


class _Renders:
    """`render()` through the software renderer, created on first use; the closed-env
    guard; pickling through the env state."""

    _renderer = None
    _closed = False
    # Whether a reset (or the single env's set_state) has succeeded; True for envs
    # unpickled from before the flag existed.
    _started = True

    def _frame(self, i: int) -> np.ndarray:
        if self._renderer is None:
            from ..render import Renderer

            self._renderer = Renderer(**self._camera)
        return self._renderer.render(self._batch.render_state(i))

    def _open(self):
        """The native batch; raises ClosedEnvironmentError after `close()`."""
        if self._closed:
            raise ClosedEnvironmentError(
                f"{type(self).__name__} is closed: every call but close() raises; make a new env"
            )
        return self._batch

    def close(self, **kwargs):
        """Free the worlds; any later call but `close()` raises `ClosedEnvironmentError`."""
        self._closed = True
        self._batch = None
        self._renderer = None

    @property
    def closed(self) -> bool:
        return self._closed

    @closed.setter
    def closed(self, value):
        # VectorEnv.close() sets it after close_extras(); the guard follows _closed.
        self._closed = self._closed or bool(value)

    @property
    def spec(self):
        return self.__dict__.get("_spec")

    @spec.setter
    def spec(self, value):
        # gymnasium.make sets the spec after construction; its `hand` becomes the preset
        # name or the TOML text, so that spec.to_json() and gym.make(spec) round-trip, and
        # its `max_episode_steps` is the env's own limit (registered as None: the limit is
        # Rust's, and tools such as Minari read it from the spec).
        if value is not None:
            import dataclasses

            if "hand" in (value.kwargs or {}):
                value = dataclasses.replace(
                    value, kwargs={**value.kwargs, "hand": _hand_argument(value.kwargs["hand"])}
                )
            if value.max_episode_steps is None and getattr(self, "max_episode_steps", None) is not None:
                value = dataclasses.replace(value, max_episode_steps=int(self.max_episode_steps))
        self.__dict__["_spec"] = value

    def __getstate__(self):
        b = self._open()
        d = {k: v for k, v in self.__dict__.items() if k not in ("_batch", "_renderer")}
        d["_native_state"] = {
            "states": [b.get_state(i) for i in range(b.num_envs)],
            "time_limit": b.max_episode_steps,
            "autoreset_mode": b.autoreset_mode,
            "pending_resets": b.pending_resets.tolist(),
        }
        return d

    def __setstate__(self, d):
        native = d.pop("_native_state")
        self.__dict__.update(d)
        self._renderer = None
        task, hand, n, threads, args, task_config = self._build_args
        b = _native.make_batch(task, hand, n, threads, args, task_config)
        b.set_time_limit(native["time_limit"])
        b.autoreset_mode = native["autoreset_mode"]
        for i, s in enumerate(native["states"]):
            b.set_state(i, s)
        b.pending_resets = native["pending_resets"]
        self._batch = b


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
            raise ArgumentError(
                "argument `task_config`: expected a dict of config fields (see "
                f"deltahands.tasks.default_config({entry.name!r})), got {type(task_config).__name__}"
            )
        # Only the arguments given go to Rust: the defaults are Rust's.
        args = {k: v for k, v in kwargs.items() if k in defaults and k not in ("hand", "task_config")}
        self._build_args = (entry.native_name, spec, num_envs, threads, args or None, task_config)
        self._build_kwargs = args
        self._batch = _native.make_batch(*self._build_args)
        self.hand = spec
        self.num_threads = threads
        self.observation_layout = self._batch.observation_layout
        self.info_keys = tuple(self._batch.info_keys)
        #: The episode's time limit in env steps: the env's own (Rust truncates), the
        #: level's default unless `max_episode_steps` or the task config's says otherwise.
        self.max_episode_steps = int(self._batch.max_episode_steps)
        cfg = self._batch.config
        self._kwargs = {
            "hand": spec,
            **{k: cfg[k] for k in defaults if k not in ("hand", "task_config")},
            "task_config": task_config,
        }
        return threads

    @property
    def config(self) -> dict:
        """The task config this env runs (every field, resolved; see
        `deltahands.tasks.default_config`)."""
        return self._open().config


def _hand_argument(hand) -> str:
    """The `hand` argument as text a spec can hold: the preset name for a preset, else
    the spec's TOML."""
    if isinstance(hand, str):
        return hand
    if isinstance(hand, _native.HandSpec):
        if hand.name in _native.HandSpec.presets() and _native.HandSpec.preset(hand.name).to_toml() == hand.to_toml():
            return hand.name
        return hand.to_toml()
    return str(hand)


class DeltaHandsEnv(_Renders, _Task, gym.Env):
    """One world of a task (the batch with one env)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, config: dict | None = None, **kwargs):
        # RLlib passes its env_config positionally: a dict of these same arguments.
        if config is not None:
            if not isinstance(config, dict):
                raise ArgumentError(
                    "argument `config`: expected a dict of env arguments (RLlib's env_config), got "
                    f"{type(config).__name__}"
                )
            kwargs = {**dict(config), **kwargs}
        self._build(1, kwargs)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self._batch.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self._batch.act_dim,), np.float32)
        self._pending = None
        self._seeded = False
        self._started = False  # a reset or set_state has succeeded

    def reset(self, *, seed=None, options=None):
        b = self._open()
        seed = check_seed(seed)
        state = (options or {}).get("state")
        if state is not None:
            # The state has the env's generator: the seed only seeds `np_random`. A bad
            # state raises before anything changes.
            obs = self.set_state(state)
            super().reset(seed=seed)
            return obs, {}
        super().reset(seed=seed)
        # The batch resets an ended episode in the step that ends it (same-step
        # autoreset); an unseeded reset right after returns that episode's first
        # observation instead of drawing another one.
        pending, self._pending = self._pending, None
        self._started = True
        if seed is None and pending is not None:
            return pending, {}
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        obs = b.reset(seed)
        return obs[0], {}

    def step(self, action):
        b = self._open()
        if not self._started:
            raise gym.error.ResetNeeded(
                "call reset() before step() (neither a reset nor a set_state of this env has succeeded yet)"
            )
        # A float32 vector of the right shape goes straight to the native step, which
        # checks it is finite and clips it as `as_actions` does; anything else is
        # converted (or refused) here first.
        if not (
            type(action) is np.ndarray
            and action.dtype == np.float32
            and action.shape == self.action_space.shape
            and action.flags.c_contiguous
        ):
            action = as_actions(action, self.action_space.shape)
        obs, rew, term, trunc, info, final_obs = b.step_one(action)
        if final_obs is None:
            self._pending = None
            return obs, rew, term, trunc, info
        self._pending = obs
        return final_obs, rew, term, trunc, info

    def get_state(self) -> bytes:
        """Everything of this env that changes as it steps (world, task, generator, steps
        taken), as versioned bytes; after a step that ends an episode, the next episode's
        first state (the batch resets in the same step)."""
        return self._open().get_state(0)

    def set_state(self, state: bytes) -> np.ndarray:
        """Restore a state from `get_state` of an env of the same task, hand and config
        (else `ArgumentError` naming what differs); returns its observation. The steps
        taken in its episode count toward the time limit."""
        b = self._open()
        obs = b.set_state(0, _as_state(state))
        self._pending = None
        self._seeded = self._started = True
        return obs

    @property
    def elapsed_steps(self) -> int:
        """Env steps of the current episode so far."""
        return self._open().elapsed_steps(0)

    def task_state(self) -> dict:
        """The task's state for scripted policies (see the task's docstring)."""
        return self._open().task_state(0)

    def render(self):
        """With `render_mode="rgb_array"`: a 480 x 480 RGB image of the scene."""
        self._open()
        if self.render_mode != "rgb_array":
            return None
        return self._frame(0)

    def inject_fault(self):
        """Make the next step fail (for tests of physics-error handling)."""
        self._open().inject_fault(0)

    def inject_panic(self):
        """Make the next reset or step panic in Rust, as a bug would (for tests of
        `InternalError`); the env is unusable afterwards."""
        self._open().inject_panic(0)


def _as_state(state) -> bytes:
    if not isinstance(state, (bytes, bytearray, memoryview)):
        raise ArgumentError(f"argument `state`: expected the bytes of get_state(), got {type(state).__name__}")
    return bytes(state)


_MODES = {
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.DISABLED: "disabled",
}


def _autoreset_mode(mode) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if mode == m.value or (isinstance(mode, str) and mode.lower() in (m.value.lower(), m.name.lower())):
            return m
    allowed = ", ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AutoresetMode)
    raise ArgumentError(f"argument `autoreset_mode`: allowed {allowed}, got {mode!r}")


class DeltaHandsVectorEnv(_Renders, _Task, VectorEnv):
    """Many worlds of a task stepped in parallel in Rust, with Gymnasium's autoreset modes
    (next-step by default, as Gymnasium 1.x's own vector envs)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs):
        self.num_envs = check_num_envs(num_envs)
        mode = _autoreset_mode(autoreset_mode)
        self._build(self.num_envs, kwargs)
        self._batch.autoreset_mode = _MODES[mode]
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (self._batch.obs_dim,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self._batch.act_dim,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._seeded = False
        self._started = False  # a reset or a set_state has succeeded
        self._ended = np.zeros(self.num_envs, bool)

    def reset(self, *, seed=None, options=None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env, or with `options={"reset_mask": mask}` (a bool array) those
        where it is true; `options={"state": states}` (a sequence of `num_envs` states from
        `get_state` or None) restores the envs with a state instead."""
        b = self._open()
        if isinstance(seed, (list, tuple)):
            raise ArgumentError("argument `seed`: pass one integer; env i is seeded seed + i")
        seed = check_seed(seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        states = options.pop("state", None)
        if mask is not None:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ArgumentError(
                    f"argument `options['reset_mask']`: expected a numpy bool array of shape ({self.num_envs},), "
                    f"got {mask!r}"
                )
            if not mask.any():
                raise ArgumentError("argument `options['reset_mask']`: at least one value must be True")
        if states is not None and (not isinstance(states, (list, tuple, np.ndarray)) or len(states) != self.num_envs):
            raise ArgumentError(
                f"argument `options['state']`: expected a sequence of {self.num_envs} states (bytes or None)"
            )
        if states is not None:
            # A bad state raises before anything changes: every state is tried on its
            # env first, and the envs are put back if one fails.
            before = [b.get_state(i) for i in range(self.num_envs)]
            try:
                for i, s in enumerate(states):
                    if s is not None:
                        b.set_state(i, _as_state(s))
            finally:
                for i in range(self.num_envs):
                    b.set_state(i, before[i])
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        obs = b.reset(seed, None if mask is None else mask.tolist())
        self._ended[mask if mask is not None else slice(None)] = False
        for i, s in enumerate(states or ()):
            if s is not None:
                obs[i] = self.set_state(i, s)
        self._started = True
        return obs, {}

    def step(self, actions):
        b = self._open()
        if not self._started:
            raise gym.error.ResetNeeded(
                "call reset() before step() (neither a reset nor a set_state of these envs has succeeded yet)"
            )
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise gym.error.ResetNeeded(
                f"envs {np.flatnonzero(self._ended).tolist()} ended their episodes: with autoreset_mode DISABLED "
                "reset them first (reset(options={'reset_mask': mask}))"
            )
        a = as_actions(actions, self.action_space.shape)
        obs, rew, term, trunc, final_obs, info, final_info, valid = b.step(a)
        done = term | trunc
        infos: dict[str, Any] = {}
        # The native columns are fresh arrays, zero (False) wherever `valid` (or `done`,
        # for the final infos) is not set: they are the infos as they are.
        if valid.any():
            for k in self.info_keys:
                infos[k] = info[k]
                infos[f"_{k}"] = valid.copy()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            # `final_obs` holds the ended envs' rows only, in env order.
            fo = np.full(self.num_envs, None, dtype=object)
            for j, i in enumerate(np.flatnonzero(done)):
                fo[i] = final_obs[j]
            infos["final_obs"] = fo
            infos["_final_obs"] = done.copy()
            infos["final_info"] = {}
            for k in self.info_keys:
                infos["final_info"][k] = final_info[k]
                infos["final_info"][f"_{k}"] = done.copy()
            infos["_final_info"] = done.copy()
        if self.autoreset_mode == AutoresetMode.DISABLED:
            self._ended |= done
        return obs, rew.astype(np.float64), term, trunc, infos

    def get_state(self, i: int) -> bytes:
        """Env i's state (see `DeltaHandsEnv.get_state`)."""
        return self._open().get_state(_index(i, self.num_envs))

    def set_state(self, i: int, state: bytes) -> np.ndarray:
        """Restore env i from a state of `get_state` (of an env of the same task, hand and
        config) and return its observation, which the next step continues from; no reset
        is pending for it afterwards."""
        i = _index(i, self.num_envs)
        obs = self._open().set_state(i, _as_state(state))
        self._ended[i] = False
        # A restored state is as good as a reset (training resumes this way, env by env).
        self._started = True
        return obs

    def elapsed_steps(self, i: int) -> int:
        """Env steps of env i's current episode so far."""
        return self._open().elapsed_steps(_index(i, self.num_envs))

    def task_state(self, i: int) -> dict:
        """The task's state of env i for scripted policies (see the task's docstring)."""
        return self._open().task_state(_index(i, self.num_envs))

    def render(self):
        """With `render_mode="rgb_array"`: a tuple of 480 x 480 RGB images, one per env."""
        self._open()
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._frame(i) for i in range(self.num_envs))

    def inject_fault(self, i: int):
        """Make env i's next step fail (for tests of physics-error handling)."""
        self._open().inject_fault(_index(i, self.num_envs))

    def inject_panic(self, i: int):
        """Make env i's next reset or step panic in Rust, as a bug would (for tests of
        `InternalError`); the env is unusable afterwards."""
        self._open().inject_panic(_index(i, self.num_envs))


def _index(i, n) -> int:
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
        raise ArgumentError(f"argument `i`: expected an env index in 0..{n - 1}, got {i!r}")
    return int(i)

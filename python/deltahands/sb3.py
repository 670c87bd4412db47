"""A native stable-baselines3 ``VecEnv`` over the Rust batch (no Dummy/Subproc wrapper).

>>> from deltahands.sb3 import make_vec_env
>>> venv = make_vec_env("DeltaHands/CubeReposition-v0", num_envs=8, seed=0, hand="paper-9")
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvObs, VecEnvStepReturn

from .errors import ArgumentError


class DeltaHandsVecEnv(VecEnv):
    """SB3 view of a DeltaHands vector env: same-step autoreset, with each ended episode's
    last observation in ``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]``
    set when it ended on the time limit (or a physics error) rather than a termination."""

    def __init__(self, venv: gym.vector.VectorEnv):
        self.venv = venv
        self.render_mode = venv.render_mode
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions = None
        self._first_reset = True

    def reset(self) -> VecEnvObs:
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        if seed is None and self._first_reset:
            seed = int(np.random.SeedSequence().entropy % (2**63))
        self._first_reset = False
        obs, _ = self.venv.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.venv._open()
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rew, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        live = info.get("_is_success", np.zeros(self.num_envs, bool))
        keys = self.venv.info_keys
        for i in range(self.num_envs):
            if dones[i]:
                fi = info["final_info"]
                d = {k: fi[k][i].item() for k in keys}
                d["terminal_observation"] = info["final_obs"][i]
                d["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            elif live[i]:
                d = {k: info[k][i].item() for k in keys}
            else:
                d = {}
            infos[i] = d
        return obs, rew.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One RGB frame per env (with `render_mode="rgb_array"`), for `render()` and
        `VecVideoRecorder`."""
        if self.render_mode != "rgb_array":
            self.venv._open()
            return [None for _ in range(self.num_envs)]
        return list(self.venv.render())

    def get_state(self, i: int) -> bytes:
        """Env i's state (see `deltahands.envs.DeltaHandsVectorEnv.get_state`)."""
        return self.venv.get_state(i)

    def set_state(self, i: int, state: bytes) -> np.ndarray:
        """Restore env i's state; returns its observation (see the vector env's)."""
        return self.venv.set_state(i, state)

    def _targets(self, indices) -> Sequence[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self.venv, method_name)(*method_args, **method_kwargs) for _ in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._targets(indices)]


def make_vec_env(env_id: str, num_envs: int, seed: int | None = None, **kwargs) -> DeltaHandsVecEnv:
    """A native SB3 VecEnv of `num_envs` worlds of a registered DeltaHands env; `kwargs`
    are the env's arguments (`hand=`, `control=`, `num_threads=`, ...)."""
    if not isinstance(env_id, str) or not env_id.startswith("DeltaHands/"):
        raise ArgumentError(f"argument `env_id`: expected a DeltaHands env id, got {env_id!r}")
    if kwargs.get("autoreset_mode", "same_step") not in ("same_step", gym.vector.AutoresetMode.SAME_STEP):
        raise ArgumentError(
            f"argument `autoreset_mode`: SB3's VecEnv resets in the step that ends an episode (same-step); got "
            f"{kwargs['autoreset_mode']!r}"
        )
    kwargs["autoreset_mode"] = gym.vector.AutoresetMode.SAME_STEP
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    out = DeltaHandsVecEnv(venv)
    if seed is not None:
        out.seed(seed)
    return out


__all__ = ["DeltaHandsVecEnv", "make_vec_env"]

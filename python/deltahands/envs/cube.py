"""``DeltaHands/CubeReposition-v0``: in-hand cube repositioning with a soft DeltaHand."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from .. import _native
from ..errors import ArgumentError
from ._common import as_actions, check_num_envs, check_num_threads, check_render_mode, reject_unknown, resolve_hand

OPTIONS = ("hand", "control", "action_mode", "wrist", "privileged", "start", "max_episode_steps", "num_threads", "render_mode")
INFO_KEYS = ("is_success", "physics_error", "dropped", "goal_distance", "yaw_error")

DOC = """
    ## Description
    A DeltaHand (palm down, 1 to 6 soft linear Delta fingers; by default the paper's
    9-actuator hand) holds a cube and must move it to a goal position and yaw. The cube
    (edge 28 to 32 mm, mass 20 to 40 g, friction 0.4 to 0.8, drawn per episode) is pinched by
    the fingers 20 mm above the table. Physics: rapier3d, 10 ms steps, 20 Hz control (5 physics
    steps per env step), soft fingertips with the compliance documented in the README.

    ## Action Space
    `Box(-1, 1, (k,), float32)`; finite actions outside [-1, 1] are clipped to the box, NaN or
    inf raise `ArgumentError`. `k` depends on `control`:
    - `"actuators"` (default): one value per actuator (12, 9 or 5 for the paper hands), -1 fully
      retracted, +1 full stroke (20 mm).
    - `"fingertips"`: 3 per finger, the platform target on each axis of the finger's workspace
      box (hand frame); through hand IK and the projection P, clamped to the stroke.
    - `"synergy:<name>"`: the latent of a software synergy (`square` 4, `circle` 3,
      `circle_xy` 5; `circle_xy` suits the cube: radius, twist, height, centre x, y).
    With `action_mode="delta"` the action moves the (normalised) target by at most 0.1 per step
    and the accumulated target stays in [-1, 1]. With `wrist=True` four more values command the
    palm: x, y, z velocity (up to 0.1 m/s) and yaw rate (up to 1 rad/s), the palm kept within
    5 cm of its home position. The actuators are servos of at most 15 mm/s: a target is not
    reached at once.

    ## Observation Space
    `Box(-inf, inf, (d,), float32)`, SI units, world frame (z up), terms in order
    (`env.observation_layout` lists them with their sizes):
    - `actuator_positions` (m, measured), `actuator_targets` (m);
    - `palm_pose` (position m, cos and sin of yaw) when `wrist=True`;
    - `goal`: position (m) and cos, sin of the goal yaw;
    privileged (dropped with `privileged=False`; a real DeltaHand senses none of them):
    - `fingertip_positions` (3 per finger, m), `fingertip_forces` (3 per finger, N, contact
      force on each tip);
    - `cube_pose`: position (m) and quaternion (w, x, y, z); `cube_velocity`: linear (m/s) and
      angular (rad/s);
    - `goal_error`: goal minus cube position (m) and yaw error (rad, modulo the cube's
      quarter-turn symmetry).

    ## Rewards
    Per step: `1 / (1 + d / 0.01 m) + 1 / (1 + e / 0.1 rad) - 0.01 |a|^2`, plus 1 while within
    the success thresholds, plus 10 once when success is first reached, minus 10 on a drop; `d`
    is the position error, `e` the yaw error. The shaping terms are positive (up to 1 each per
    step) and success does not end the episode, so dropping the cube never pays and holding it
    at the goal does. A physics error gives 0.

    ## Starting State
    The hand pinches the cube 20 mm above the table (an initial grasp made during reset; its
    springs start loaded, so no closing motion is needed); cube position jittered by 1 mm, yaw
    45 deg +- 0.05 rad (faces toward the fingers). `start="table"` starts with the cube on the
    table between the open fingers. The goal is the start pose offset by a point in a disc of
    8 mm radius, a height within +-4 mm and a yaw within +-0.4 rad, at least 6 mm or 0.15 rad
    away; goals are drawn the same way for every hand. `reset` returns an empty info.

    ## Episode End
    `info["is_success"]` is true while the position error is under 5 mm and the yaw error under
    0.1 rad and have been for at least 5 consecutive steps; the episode goes on (an episode
    counts as a success when it is true at its last step, as in Gymnasium-Robotics' hand
    tasks). Terminated on a drop (the cube 15 mm below its start or 30 mm away sideways,
    `info["dropped"]`); truncated at `max_episode_steps` (100, 5 s). A physics
    error (non-finite state, a body escaping) truncates the episode with zero reward and
    `info["physics_error"]`; its final observation has non-finite values set to 0.

    ## Arguments
    `hand` (preset name, TOML path or `HandSpec`; default `"paper-9"`), `control`,
    `action_mode`, `wrist` (False), `privileged` (True), `start` (`"hand"` or `"table"`),
    `max_episode_steps` (100), `num_threads` (single env: 1; vector env: all cores),
    `render_mode` (None or `"rgb_array"`: a 480 x 480 image of the palm, the Delta links drawn
    from the kinematics, the tips, the table, the cube and the goal as a green wireframe).
    Unknown arguments raise `ArgumentError`.

    ## Version History
    - v0: first version.
"""


def _native_batch(num_envs, hand, control, action_mode, wrist, privileged, start, max_episode_steps, num_threads):
    spec = resolve_hand(hand)
    if not isinstance(control, str):
        raise ArgumentError(f"argument `control`: expected a string, got {control!r}")
    if not isinstance(max_episode_steps, (int, np.integer)) or isinstance(max_episode_steps, bool) or max_episode_steps < 1:
        raise ArgumentError(f"argument `max_episode_steps`: expected an integer >= 1, got {max_episode_steps!r}")
    batch = _native.CubeBatch(
        spec,
        num_envs,
        num_threads,
        control=control,
        action_mode=action_mode,
        wrist=bool(wrist),
        privileged=bool(privileged),
        start=start,
        max_episode_steps=int(max_episode_steps),
    )
    return spec, batch


class _Renders:
    """`render()` through the software renderer, created on first use."""

    _renderer = None

    def _frame(self, i: int) -> np.ndarray:
        if self._renderer is None:
            from ..render import Renderer

            self._renderer = Renderer()
        return self._renderer.render(self._batch.render_state(i))


class CubeRepositionEnv(_Renders, gym.Env):
    __doc__ = "In-hand cube repositioning, one world (the batch with one env)." + DOC

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        hand="paper-9",
        control="actuators",
        action_mode="absolute",
        wrist=False,
        privileged=True,
        start="hand",
        max_episode_steps=100,
        num_threads=None,
        render_mode=None,
        **kwargs,
    ):
        reject_unknown(kwargs, OPTIONS)
        self.render_mode = check_render_mode(render_mode)
        threads = check_num_threads(num_threads, 1)
        self.hand, self._batch = _native_batch(1, hand, control, action_mode, wrist, privileged, start, max_episode_steps, threads)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self._batch.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self._batch.act_dim,), np.float32)
        self.observation_layout = self._batch.observation_layout
        self._kwargs = dict(hand=self.hand, control=control, action_mode=action_mode, wrist=wrist, privileged=privileged, start=start, max_episode_steps=max_episode_steps)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        # The batch resets an ended episode in the step that ends it (same-step
        # autoreset); an unseeded reset right after returns that episode's first
        # observation instead of drawing another one.
        pending, self._pending = getattr(self, "_pending", None), None
        if seed is None and pending is not None:
            return pending, {}
        if seed is None and not getattr(self, "_seeded", False):
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        obs = self._batch.reset(seed)
        return obs[0], {}

    def step(self, action):
        a = as_actions(action, self.action_space.shape)[None, :]
        obs, rew, term, trunc, _final_obs, info, final_info = self._batch.step(a)
        done = bool(term[0] or trunc[0])
        src = final_info if done else info
        out = {k: src[k][0].item() for k in INFO_KEYS}
        self._pending = obs[0] if done else None
        o = _final_obs[0] if done else obs[0]
        return o, float(rew[0]), bool(term[0]), bool(trunc[0]), out

    def task_state(self):
        """Goal position (m), goal yaw (rad), cube half edge (m) and palm position (m)."""
        return self._batch.task_state(0)

    def render(self):
        """With `render_mode="rgb_array"`: a 480 x 480 RGB image of the scene."""
        if self.render_mode != "rgb_array":
            return None
        return self._frame(0)


class CubeRepositionVectorEnv(_Renders, VectorEnv):
    __doc__ = "In-hand cube repositioning, many worlds stepped in parallel in Rust." + DOC

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        hand="paper-9",
        control="actuators",
        action_mode="absolute",
        wrist=False,
        privileged=True,
        start="hand",
        max_episode_steps=100,
        num_threads=None,
        render_mode=None,
        **kwargs,
    ):
        reject_unknown(kwargs, OPTIONS + ("num_envs",))
        self.num_envs = check_num_envs(num_envs)
        self.render_mode = check_render_mode(render_mode)
        threads = check_num_threads(num_threads, self.num_envs)
        self.hand, self._batch = _native_batch(self.num_envs, hand, control, action_mode, wrist, privileged, start, max_episode_steps, threads)
        self.num_threads = threads
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (self._batch.obs_dim,), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self._batch.act_dim,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_layout = self._batch.observation_layout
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
            for k in INFO_KEYS:
                infos[k] = np.where(live, info[k], np.zeros_like(info[k]))
                infos[f"_{k}"] = live.copy()
        if done.any():
            fo = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                fo[i] = final_obs[i]
            infos["final_obs"] = fo
            infos["_final_obs"] = done.copy()
            infos["final_info"] = {}
            for k in INFO_KEYS:
                infos["final_info"][k] = np.where(done, final_info[k], np.zeros_like(final_info[k]))
                infos["final_info"][f"_{k}"] = done.copy()
            infos["_final_info"] = done.copy()
        return obs, rew.astype(np.float64), term, trunc, infos

    def task_state(self, i: int):
        """Goal position (m), goal yaw (rad), cube half edge (m) and palm position (m) of env i."""
        return self._batch.task_state(i)

    def render(self):
        """With `render_mode="rgb_array"`: a tuple of 480 x 480 RGB images, one per env."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._frame(i) for i in range(self.num_envs))

    def inject_fault(self, i: int):
        """Make env i's next step fail (for tests of physics-error handling)."""
        self._batch.inject_fault(i)

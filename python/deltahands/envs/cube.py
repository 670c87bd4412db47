"""``DeltaHands/CubeReposition-v0``: in-hand cube repositioning with a soft DeltaHand."""

from __future__ import annotations

import numpy as np

from ..errors import UsefulStateUnavailable
from ._base import DeltaHandsEnv, DeltaHandsVectorEnv
from ._common import VERSION_HISTORY_SHARED, layout_slices
from .entry import Curve, TaskEntry

DOC = """
    ## Description
    A DeltaHand (palm down, 1 to 6 soft linear Delta fingers; by default the paper's
    9-actuator hand) holds a cube and must move it to a goal position and yaw. The cube
    (edge 28 to 32 mm, mass 20 to 40 g, friction 0.4 to 0.8, drawn per episode) is pinched by
    the fingers 20 mm above the table. Physics: rapier3d, 10 ms steps, 20 Hz control (5 physics
    steps per env step), soft fingertips with the compliance documented in docs/physics.md.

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
    table between the open fingers. With `start="hand"` a hand whose fingers cannot hold the
    cube there (too few around it, or a gap of more than half a turn between neighbours, as
    the `two-finger` preset) is refused at construction: a 0.5 s hold of the start grasp is
    simulated with the heaviest, most slippery cube at the smallest and the largest size,
    and a drop raises `ConfigError` on `hand`. The goal is the start pose offset by a point in a disc of
    8 mm radius, a height within +-4 mm and a yaw within +-0.4 rad, at least 6 mm or 0.15 rad
    away; goals are drawn the same way for every hand. `reset` returns an empty info.

    ## Episode End
    `info["is_success"]` is true while the position error is under 5 mm and the yaw error under
    0.1 rad and have been for at least 5 consecutive steps; the episode goes on (an episode
    counts as a success when it is true at its last step, as in Gymnasium-Robotics' hand
    tasks). Terminated on a drop (the cube 15 mm below its start or 30 mm away sideways,
    `info["dropped"]`); truncated at the env's time limit, 100 steps (5 s) unless
    `max_episode_steps` says otherwise (the env's own, in Rust, in every env kind; see
    Arguments); the step that reaches the limit is truncated even when it also terminates. A physics
    error (non-finite state, a body escaping) truncates the episode with zero reward and
    `info["physics_error"]`; its final observation has non-finite values set to 0.

    ## Arguments
    - `hand` (default `"paper-9"`): preset name, TOML path or `HandSpec`.
    - `control` (default `"actuators"`) and `action_mode` (default `"absolute"`): see Action
      Space; `wrist` (default `False`).
    - `privileged` (default `True`): include the privileged observation terms.
    - `start` (default `"hand"`): `"hand"` or `"table"`.
    - `max_episode_steps` (default `None`: 100 steps): the env's own time limit. Through
      `gymnasium.make` pass it as `task_config={"max_episode_steps": N}`: make's own
      `max_episode_steps=N` adds Gymnasium's `TimeLimit` above it, which can only shorten.
    - `task_config` (default `None`): a dict that overrides any field of the task's config,
      `deltahands.tasks.default_config("cube")` (reward weights, randomisation ranges, goal
      ranges, success thresholds, physics), for example
      `{"reward": {"drop": 20.0}, "size": [0.03, 0.03]}`; an unknown field or a bad value
      raises `ConfigError` naming it.
    - `num_threads` (single env: 1; vector env: all cores), `render_mode` (None or
      `"rgb_array"`: a 480 x 480 image of the palm, the Delta links drawn from the kinematics,
      the tips, the table, the cube and the goal as a green wireframe).
    Unknown arguments raise `UnknownArgumentError` (an `ArgumentError` and a `TypeError`). The
    vector env also takes `num_envs` and `autoreset_mode` (`gymnasium.vector.AutoresetMode` or
    its string value; default next-step, as Gymnasium 1.x's own vector envs). The state API,
    pickling and Gymnasium's autoreset modes are described in `docs/other-libraries.md`.

    ## Version History
    - v0: first version.
    - v0, 2026-12-15 (same id: no change to the dynamics, the rewards' terms or the
      success criteria): `task_config` sets any field of the task's config; the vector env
      takes `autoreset_mode` (Gymnasium's same-step, next-step or disabled; same-step stays
      the default, so existing training code and results are unchanged); a termination on
      the last allowed step also reports `truncated=True`, as Gymnasium's `TimeLimit` does
      (it reported `truncated=False`); env state (`get_state`, `set_state`,
      `reset(options={"state": s})`), pickling and copying; calls after `close()` raise
      `ClosedEnvironmentError`; `hand` accepts TOML text. The action penalty is summed
      after the task's own terms, which changes rewards in the last bits of a float.
    - v0, 2026-12-15, later (same id, dynamics unchanged): a call that raises changes
      nothing (a reset with a bad seed or state leaves the env as it was); a step before
      any successful reset or `set_state` raises Gymnasium's `ResetNeeded`; `seed` must be
      None or an integer in [0, 2**64) (`ArgumentError`; it was `OverflowError` or
      Gymnasium's error); a Rust panic raises `InternalError`.
    - v0, 2026-12-20 (same id): the soft-finger compliance's documented hard stop is now
      applied: a fingertip is kept within 20 mm of its target sideways (it had no bound, and
      a tip dragged out of its workspace, where its stiffness fades, could be flung away), and
      a hand that cannot hold the cube in the start grasp is refused at construction with a
      `ConfigError` on `hand` (every episode of it ended in a drop at its first step; the
      presets hold it except `two-finger`, which needs `start="table"`). The hold is checked
      with the hardest cubes the episodes draw, not only the middle one.
      A rollout in which no tip is pushed that far is bit-for-bit unchanged (random-action
      rollouts of paper-12, paper-9 and paper-5 checked).
"""
DOC += VERSION_HISTORY_SHARED


#: Metres of pose error per radian of yaw error: 0.1 rad counts as 5 mm, as the success
#: thresholds (5 mm, 0.1 rad) weigh them.
YAW_WEIGHT = 0.05


def _metrics(infos):
    d = np.array([i["goal_distance"] for i in infos])
    e = np.array([i["yaw_error"] for i in infos])
    return {
        "goal_distance": float(np.mean(d + YAW_WEIGHT * e)),
        "position_error": float(d.mean()),
        "yaw_error": float(e.mean()),
    }


def _summary(m):
    return {
        "final_pose_error_m": m["goal_distance"],
        "final_goal_distance_m": m["position_error"],
        "final_yaw_error_rad": m["yaw_error"],
    }


def _describe(s):
    return (
        f"final goal distance: {1e3 * s['final_goal_distance_m']:.1f} mm, yaw error "
        f"{np.degrees(s['final_yaw_error_rad']):.1f} deg; pose error (the learning curve's, position plus 5 mm "
        f"per 0.1 rad of yaw) {1e3 * s['final_pose_error_m']:.1f} mm"
    )


def _held(venv, obs, info):
    """A stable grasp: the cube not dropped (the episode still on), still (under 1 cm/s and
    0.5 rad/s) and touched by at least two fingertips (contact force over 0.05 N)."""
    sl = layout_slices(venv.observation_layout)
    if "cube_velocity" not in sl or "fingertip_forces" not in sl:
        raise UsefulStateUnavailable("needs the privileged observations (cube_velocity, fingertip_forces)")
    n = obs.shape[0]
    vel = obs[:, sl["cube_velocity"]]
    tips = np.linalg.norm(obs[:, sl["fingertip_forces"]].reshape(n, venv.hand.num_fingers, 3), axis=-1)
    return (
        (np.linalg.norm(vel[:, :3], axis=1) < 0.01)
        & (np.linalg.norm(vel[:, 3:], axis=1) < 0.5)
        & ((tips > 0.05).sum(axis=1) >= 2)
    )


TASK = TaskEntry(
    name="cube",
    id="DeltaHands/CubeReposition-v0",
    module=__name__,
    single="CubeRepositionEnv",
    vector="CubeRepositionVectorEnv",
    arguments=("wrist", "start"),
    train_config="cube_reposition.yaml",
    metrics=_metrics,
    curve=Curve("goal_distance", "pose error", "final pose error (mm, 0.1 rad = 5 mm)", 1e3, "mm", 1),
    summary=_summary,
    describe=_describe,
    useful_state=("cube held in a stable grasp (not dropped, still, >= 2 fingertips in contact)", _held),
)


class CubeRepositionEnv(DeltaHandsEnv):
    __doc__ = "In-hand cube repositioning, one world (the batch with one env)." + DOC
    TASK = TASK


class CubeRepositionVectorEnv(DeltaHandsVectorEnv):
    __doc__ = "In-hand cube repositioning, many worlds stepped in parallel in Rust." + DOC
    TASK = TASK

"""``DeltaHands/CapTwist-v0``: twisting a screw cap open with a soft DeltaHand."""

from __future__ import annotations

import numpy as np

from ._base import DeltaHandsEnv, DeltaHandsVectorEnv
from ._common import VERSION_HISTORY_SHARED
from .entry import Curve, TaskEntry

DOC = """
    ## Description
    A palm-down DeltaHand (by default the paper's 9-actuator hand) over a bottle must turn
    its screw cap open. The cap (30 mm diameter, 15 mm tall, 4 to 8 g, friction 0.6 to 1.0)
    sits on a thread of 4 mm pitch: turning it counter-clockwise (seen from above) lifts it
    one pitch per turn, and after 1.5 turns the thread lets go. The thread's friction is
    stick-slip: a static torque drawn from 5 to 25 mN m per episode (a loosened cap) and a
    kinetic torque of 0.6 to 0.9 times that, plus a viscous term of 5 mN m per rad/s while it
    slides.
    A finger reaches only a few tenths of a radian around the cap, so opening it takes a
    gait: grasp, twist, release, return, regrasp. The 5-actuator hand (`paper-5`) cannot
    twist symmetrically: each of its outer actuators drives two neighbouring fingers, so a
    tangential motion of every finger in the same sense would need one actuator to move both
    ways at once; it can only turn the cap with an asymmetric grasp, if at all. Physics:
    rapier3d, 10 ms steps, 20 Hz control.

    ## Action Space
    `Box(-1, 1, (k,), float32)`, as for `DeltaHands/CubeReposition-v0`: `control` is
    `"actuators"` (default; 12, 9 or 5 values), `"fingertips"` (3 per finger) or
    `"synergy:<name>"` (`circle`, the paper's circular opening synergy: radius, twist, height;
    `circle_xy` adds a centre offset; `square`), `action_mode` `"absolute"` or `"delta"`, and
    `wrist=True` adds palm velocity and yaw rate. Finite actions outside [-1, 1] are clipped,
    NaN or inf raise `ArgumentError`.

    ## Observation Space
    `Box(-inf, inf, (d,), float32)`, SI units, world frame (z up), terms in order
    (`env.observation_layout` lists them with their sizes):
    - `actuator_positions` (m, measured), `actuator_targets` (m);
    - `palm_pose` (position m, cos and sin of yaw) when `wrist=True`;
    - `target_turns`: the turns the level asks for (with `remove`, the thread's 1.5);
    privileged (dropped with `privileged=False`):
    - `fingertip_positions` (3 per finger, m), `fingertip_forces` (3 per finger, N);
    - `cap_angle`: cos and sin of the cap's angle on the bottle and its unwrapped turns;
      `cap_angular_velocity` (rad/s, about the bottle axis); `cap_lift` (m above its seat);
      `cap_position` (m);
    - `bottle_pose` (position m, quaternion w x y z) when `free_bottle=True`.

    ## Rewards
    Per step, in the style of Twisting-Lids (Lin et al. 2024): `20 * clip(dtheta, -0.05,
    0.05)` for the opening progress `dtheta` (rad) of the step, `- 20 * g` for the mean gap `g`
    (m) between the fingertips' and the cap's surfaces, `- 0.01 |a|^2`, and `- 0.1` times the
    actuator travel of the step (sum over actuators of |change| / stroke, the energy term);
    with `remove`, `+ 100 * clip(dlift, -0.002, 0.002)` for the lift (m) once the thread has let
    go. `+ 10` on success; `- 10` if the free bottle falls. A physics error gives 0.

    ## Starting State
    The cap screwed home (angle 0) on a bottle fixed to the table (`free_bottle=True`: standing
    free, 300 g, friction 0.6); the hand over it within 1 mm of its axis and yawed within
    +-0.1 rad, the fingertips open 4 mm outside the cap at its mid-height. `reset` returns an
    empty info.

    ## Episode End
    Terminated with `info["is_success"]` when the cap has turned `target_turns` (with `remove`:
    when the thread has let go and the cap's bottom is 10 mm clear of the neck); terminated when
    the free bottle tilts more than 0.5 rad (`info["bottle_fallen"]`). Truncated at the time
    limit (also when that step terminates): 1.5 times what the scripted gait needs (the slowest of
    100 seeds): 450 steps (22.5 s) for the default half turn; other levels get their own,
    `deltahands.envs.cap.time_limit(target_turns, remove)` (0.25: 248, 1: 855, remove: 1350),
    unless `max_episode_steps` says otherwise (the env's own limit, in Rust). A physics error
    truncates the episode with zero reward and `info["physics_error"]`. The info also has
    `turns`, `lift` (m), `contacts` (fingertips touching the cap) and `cap_released`.

    ## Arguments
    - `hand` (default `"paper-9"`): preset name, TOML path or `HandSpec`.
    - `control` (default `"actuators"`) and `action_mode` (default `"absolute"`): see Action
      Space; `wrist` (default `False`).
    - `privileged` (default `True`): include the privileged observation terms.
    - `target_turns` (default `0.5`): levels 0.25, 0.5 and 1; at most 1.5 (the thread's free
      turns) unless `remove`.
    - `remove` (default `False`), `free_bottle` (default `False`).
    - `max_episode_steps` (default `None`: the level's time limit, see Episode End).
    - `task_config` (default `None`): a dict that overrides any field of the task's config,
      `deltahands.tasks.default_config("cap")` (reward weights, thread friction ranges, cap
      mass and friction ranges, cap and bottle geometry, physics), for example
      `{"static_torque": [0.02, 0.03]}`; an unknown field or a bad value raises
      `ConfigError` naming it.
    - `num_threads` (single env: 1; vector env: all cores), `render_mode` (None or
      `"rgb_array"`).
    Unknown arguments raise `UnknownArgumentError` (an `ArgumentError` and a `TypeError`). The
    vector env also takes `num_envs` and `autoreset_mode` (`gymnasium.vector.AutoresetMode` or
    its string value; default next-step, as Gymnasium 1.x's own vector envs). The state API,
    pickling and Gymnasium's autoreset modes are described in `docs/other-libraries.md`.

    The scripted reference gait (`deltahands.policies.CapScriptedPolicy`, paper-9) opens the
    default half turn in 100 of 100 seeded episodes (seeds 1000 to 1099, 200 steps on
    average; the same with paper-12, 0 of 100 with paper-5; 100 of 100 through
    `synergy:circle`, 196 steps). With `free_bottle=True` it succeeds in 6 of 10 (seeds 1000
    to 1009: the bottle turns with the cap); with `remove=True, wrist=True` it unscrews the
    cap and lifts it off with the wrist in 5 of 5 (seeds 1000 to 1004, 444 to 668 steps; the
    stroke alone cannot lift it clear).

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
      a tip dragged out of its workspace, where its stiffness fades, could be flung away).
      A rollout in which no tip is pushed that far is bit-for-bit unchanged (random-action
      rollouts of paper-12, paper-9 and paper-5 checked). With a harder level
      (`target_turns`, `remove`) and no `max_episode_steps`, the env warns that the
      registered limit (half a turn's 450 steps) cuts it short; `deltahands train` passes
      the level's own.
"""
DOC += VERSION_HISTORY_SHARED


def time_limit(target_turns: float = 0.5, remove: bool = False) -> int:
    """The level's time limit in env steps: 1.5 times what the scripted gait needs."""
    return TASK.time_limit(target_turns=target_turns, remove=remove)


def _metrics(infos):
    t = np.array([i["turns"] for i in infos])
    return {"turns": float(t.mean()), "quarter_turn_rate": float(np.mean(t >= 0.25))}


def _summary(m):
    return {"final_turns": m["turns"], "quarter_turn_rate": m["quarter_turn_rate"]}


def _describe(s):
    return (
        f"final cap angle: {s['final_turns']:.2f} turns; at least a quarter turn in "
        f"{100 * s['quarter_turn_rate']:.0f}% of episodes"
    )


def _all_fingers(venv, obs, info):
    """Every fingertip touching the cap (`info["contacts"]` equals the number of fingers)."""
    return np.asarray(info["contacts"]) >= venv.hand.num_fingers


TASK = TaskEntry(
    name="cap",
    id="DeltaHands/CapTwist-v0",
    module=__name__,
    single="CapTwistEnv",
    vector="CapTwistVectorEnv",
    arguments=("wrist", "target_turns", "remove", "free_bottle"),
    train_config="cap_twist.yaml",
    metrics=_metrics,
    curve=Curve("turns", "cap angle", "final cap angle (turns)", 1.0, "turns", 2),
    summary=_summary,
    describe=_describe,
    useful_state=("every fingertip touching the cap", _all_fingers),
)

CAMERA = dict(eye=(0.16, -0.20, 0.19), target=(0.0, 0.0, 0.07), fov_deg=30.0)


class CapTwistEnv(DeltaHandsEnv):
    __doc__ = "Cap twisting, one world (the batch with one env)." + DOC
    TASK = TASK
    _camera = CAMERA


class CapTwistVectorEnv(DeltaHandsVectorEnv):
    __doc__ = "Cap twisting, many worlds stepped in parallel in Rust." + DOC
    TASK = TASK
    _camera = CAMERA

"""``DeltaHands/ClothFold-v0``: folding a cloth with a soft DeltaHand carried by a wrist."""

from __future__ import annotations

import numpy as np

from ._base import DeltaHandsEnv, DeltaHandsVectorEnv
from ._common import VERSION_HISTORY_SHARED
from .entry import Curve, TaskEntry

DOC = """
    ## Description
    A square cloth (0.085 to 0.095 m side, 20 x 20 particles, 0.15 to 0.3 kg/m^2) lies flat
    on the table under a palm-down DeltaHand (by default the paper's 9-actuator hand) that a
    kinematic wrist carries over it, as the Franka arm carried the hand in the paper. The
    hand must fold the cloth in half (`folds=1`, default) or in quarters (`folds=2`): pinch
    the edge that moves, lift it, carry it across the fold line, place it and let go.
    The cloth is XPBD (stretch, shear and bending links, 2.5 ms substeps) colliding with the
    table and the fingertips with static and kinetic friction; it does not push back on the
    fingers (one-way coupling) and has no self-collision. A fingertip pressing the cloth on
    the table with more than 0.1 N holds the patch under it (it can drag it, not lift it);
    two fingertips squeezing each other with more than 0.1 N hold the fold between them and
    can lift it. A pinch slips when the pull exceeds its friction limit (tip friction times
    the squeeze force) and lets go when the squeeze ends. Nothing is caught farther than
    1.5 mm from a fingertip's surface. Physics: rapier3d for the hand, 10 ms steps, 20 Hz
    control.

    ## Action Space
    `Box(-1, 1, (k + 3,), float32)`: the hand's control, as for
    `DeltaHands/CubeReposition-v0` (`control` `"actuators"` (default), `"fingertips"` or
    `"synergy:<name>"`, where `square` is the paper's folding synergy), then the wrist's
    velocity in world x, y, z (1 = 0.1 m/s), and with `wrist_yaw=True` its yaw rate (1 =
    1 rad/s). The wrist stays within 70 mm of home in x and y, 35 mm below it (where the
    fully retracted fingertips touch the table) and 60 mm above it.
    Finite actions outside [-1, 1] are clipped, NaN or inf raise `ArgumentError`.

    ## Observation Space
    `Box(-inf, inf, (d,), float32)`, SI units, world frame (z up), terms in order
    (`env.observation_layout` lists them with their sizes):
    - `actuator_positions` (m, measured), `actuator_targets` (m);
    - `palm_pose`: position (m), cos and sin of yaw;
    - `folds`: the level (1 or 2);
    - `cloth_keypoints` (27): 9 points (m) in the cloth's own grid order: the corners
      (0,0) (1,0) (0,1) (1,1), the edge midpoints (0.5,0) (0,0.5) (1,0.5) (0.5,1) and the
      centre, what a keypoint tracker on a camera image would report; the edge that moves
      is the one from (0,0) to (1,0);
    privileged (dropped with `privileged=False`):
    - `fingertip_positions` (3 per finger, m), `fingertip_forces` (3 per finger, N);
    - `held_particles`: particles each fingertip holds;
    - `particle_grid` (3 k^2, m) with `particle_grid=k`: a k x k subsample of the particles.

    ## Rewards
    SoftGym's ClothFold error `p = mean |x_a - x_b| + 1.2 mean |x_c - x_c0|` (m) over mirrored
    particle pairs (a in the part that moves, b its mirror in the part that stays, c the
    part that stays, c0 where it started), and the normalised performance `(p - p0) / (0 - p0)`
    (1 for a perfect fold, 0 flat). Per step: `10 *` the change of the normalised
    performance, `- 1.0 * g` while no fingertip pair holds the cloth, `g` the mean distance
    (m) from the two corners of the moving edge to their nearest fingertips, `- 0.01 |a|^2`;
    `+ 10` on success. A physics error gives 0. For `folds=2` the part that stays is the
    quarter at the corner (1,1), and every other particle pairs with its double mirror there.

    ## Starting State
    The cloth flat on the table, centred within 3 mm of the origin and yawed within
    +-0.05 rad (the arm has placed the hand roughly square to it; the wrist does not turn by
    default); stretch (5e-8 to 2e-7 m/N) and bending (0.3 to 3 m/N) compliance, areal density
    and its friction with the table (static 0.5 to 0.7) and the fingertips (0.8 to 1.0; kinetic
    0.85 of static) drawn per episode. The palm over the origin with the fingertips at mid stroke 15 mm above the
    table, spread on a 35 mm ring. `reset` returns an empty info.

    ## Episode End
    Terminated with `info["is_success"]` when the normalised performance is at least 0.8
    and no fingertip holds the cloth (placed and let go). Truncated at the time limit (also
    when that step terminates): 1.5
    times what the scripted fold needs per fold (the slowest of 100 seeds, 83 steps),
    125 steps (6.25 s) for one fold; a level gets its own, `deltahands.envs.cloth.time_limit(folds)`
    (249 for two folds, 1.6 times the at most 152 steps that the scripted two-fold gait
    takes), unless `max_episode_steps` says otherwise (the env's own limit, in Rust). A physics error (non-finite
    cloth or body state, a body escaping)
    truncates the episode with zero reward and `info["physics_error"]`. The info also has
    `normalized_performance`, `fold_error` (m), `held` (particles held), `pinched` (held
    between two fingertips), `released` and `max_stretch`.

    ## Arguments
    - `hand` (default `"paper-9"`): preset name, TOML path or `HandSpec`.
    - `control` (default `"actuators"`) and `action_mode` (default `"absolute"`): see Action
      Space; `wrist_yaw` (default `False`).
    - `privileged` (default `True`): include the privileged observation terms.
    - `folds` (default `1`): 1 or 2.
    - `particle_grid` (default `0`): 0 (none) or 2 to the particles per side (20).
    - `max_episode_steps` (default `None`: the level's time limit, see Episode End).
    - `task_config` (default `None`): a dict that overrides any field of the task's config,
      `deltahands.tasks.default_config("cloth")` (reward weights, the cloth's randomisation
      ranges, its grid, substeps and pinch model, the success threshold, physics), for
      example `{"reward": {"reach": 2.0}, "side": [0.09, 0.09]}`; an unknown field or a bad
      value raises `ConfigError` naming it.
    - `num_threads` (single env: 1; vector env: all cores), `render_mode` (None or
      `"rgb_array"`).
    Unknown arguments raise `UnknownArgumentError` (an `ArgumentError` and a `TypeError`). The
    vector env also takes `num_envs` and `autoreset_mode` (`gymnasium.vector.AutoresetMode` or
    its string value; default next-step, as Gymnasium 1.x's own vector envs). The state API,
    pickling and Gymnasium's autoreset modes are described in `docs/other-libraries.md`.

    The scripted reference fold (`deltahands.policies.ClothScriptedPolicy`, privileged
    observations: two fingertip pairs pinch the moving edge near its corners, the wrist carries
    them round the fold line, places them, the pairs open) succeeds in 99 of 100 seeded
    episodes with paper-9 (seeds 1000 to 1099; mean final normalised performance 0.83, 76
    steps on average), 95 with paper-12 and 88 with paper-5. With `folds=2` it folds a second
    time, its gait turned a quarter turn on the doubled strip (the moving edge from the
    crease end (0,0.5) to the corner (0,1)), pinching the short doubled edge nearer its ends:
    92 of 100 episodes reach the success threshold with paper-9 (94 with paper-12, 93 with
    paper-5), mean final normalised performance 0.84, 146 steps on average.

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
      Gymnasium's error); a Rust panic raises `InternalError`; `ClothScriptedPolicy` folds twice with `folds=2`.
    - v0, 2026-12-20 (same id): the soft-finger compliance's documented hard stop is now
      applied: a fingertip is kept within 20 mm of its target sideways (it had no bound, and
      a tip dragged out of its workspace, where its stiffness fades, could be flung away).
      A rollout in which no tip is pushed that far is bit-for-bit unchanged (the scripted
      folds and the committed paper-9 model's evaluation checked; random-action rollouts
      do push tips that far and differ). `ClothScriptedPolicy`'s second fold pinches the
      doubled edge nearer its ends (`ClothScriptedPolicy.SECOND`): 92% of two-fold
      episodes succeed, from 22% (a policy change; the env is unchanged). With `folds=2`
      and no `max_episode_steps`, the env warns that the registered limit (one fold's 125
      steps) cuts the level short (its own is 249); `deltahands train` passes the level's.
"""
DOC += VERSION_HISTORY_SHARED


def time_limit(folds: int = 1) -> int:
    """The level's time limit in env steps: 1.5 times what the scripted fold needs."""
    return TASK.time_limit(folds=folds)


def _metrics(infos):
    p = np.array([i["normalized_performance"] for i in infos])
    return {"normalized_performance": float(p.mean()), "half_fold_rate": float(np.mean(p >= 0.5))}


def _summary(m):
    return {"final_normalized_performance": m["normalized_performance"], "half_fold_rate": m["half_fold_rate"]}


def _describe(s):
    return (
        f"final normalised performance: {s['final_normalized_performance']:.2f}; at least 0.5 in "
        f"{100 * s['half_fold_rate']:.0f}% of episodes"
    )


def _pinched(venv, obs, info):
    """The cloth pinched between fingertips (`info["pinched"]`)."""
    return np.asarray(info["pinched"]).astype(float) >= 1


TASK = TaskEntry(
    name="cloth",
    id="DeltaHands/ClothFold-v0",
    module=__name__,
    single="ClothFoldEnv",
    vector="ClothFoldVectorEnv",
    arguments=("wrist_yaw", "folds", "particle_grid"),
    train_config="cloth_fold.yaml",
    metrics=_metrics,
    curve=Curve("normalized_performance", "normalised performance", "final normalised performance", 1.0, "", 2),
    summary=_summary,
    describe=_describe,
    useful_state=("cloth pinched between fingertips (info['pinched'])", _pinched),
)
CAMERA = dict(eye=(0.17, -0.20, 0.10), target=(0.0, 0.01, 0.012), fov_deg=34.0)


class ClothFoldEnv(DeltaHandsEnv):
    __doc__ = "Cloth folding, one world (the batch with one env)." + DOC
    TASK = TASK
    _camera = CAMERA


class ClothFoldVectorEnv(DeltaHandsVectorEnv):
    __doc__ = "Cloth folding, many worlds stepped in parallel in Rust." + DOC
    TASK = TASK
    _camera = CAMERA

"""``DeltaHands/CableArrange-v0``: straightening a cable with a soft DeltaHand carried by a wrist."""

from __future__ import annotations

import numpy as np

from ._base import DeltaHandsEnv, DeltaHandsVectorEnv
from ._common import VERSION_HISTORY_SHARED
from .entry import Curve, TaskEntry

DOC = """
    ## Description
    The paper's third manipulation task, cable arrangement: a cable (0.18 to 0.22 m long,
    3.5 mm radius, 40 particles) lies loose on the table, an S, a hook or a U, under a
    palm-down DeltaHand (by default the paper's 9-actuator hand) that a kinematic wrist
    carries over it, as the Franka arm carried the hand in the paper. The hand must
    straighten it (`goal="straight"`, default) or lay it along a goal curve
    (`goal="shape"`). The cable is an XPBD rod (stretch and bending links, 2.5 ms
    substeps, no torsion) colliding with the table, the fingertips and itself (a strand
    cannot pass through another), with static and kinetic friction; it does not push back
    on the fingers (one-way coupling). A fingertip pressing the cable on the table with
    more than 0.1 N holds the particles under it (it can drag the cable, not lift it); two
    fingertips squeezing each other with more than 0.1 N hold the cable between them and
    can lift it. A hold slips when the pull exceeds its friction limit (tip friction times
    the force) and lets go when the press or squeeze ends. Nothing is caught farther than
    1.5 mm from a fingertip's surface. Physics: rapier3d for the hand, 10 ms steps, 20 Hz
    control. The model, and what it leaves out, is in `docs/cable.md`.

    ## Action Space
    `Box(-1, 1, (k + 3,), float32)`: the hand's control, as for
    `DeltaHands/CubeReposition-v0` (`control` `"actuators"` (default), `"fingertips"` or
    `"synergy:<name>"`, where `square` is the paper's folding synergy, which the paper uses
    for the cable), then the wrist's velocity in world x, y, z (1 = 0.1 m/s), and with
    `wrist_yaw=True` its yaw rate (1 = 1 rad/s). The wrist stays within 120 mm of home in
    x and y (a straight cable is up to 0.22 m long: the hand reaches both its ends), 35
    mm below it (where the fully retracted fingertips touch the table) and 60 mm above it.
    Finite actions outside [-1, 1] are clipped, NaN or inf raise `ArgumentError`.

    ## Observation Space
    `Box(-inf, inf, (d,), float32)`, SI units, world frame (z up), terms in order
    (`env.observation_layout` lists them with their sizes):
    - `actuator_positions` (m, measured), `actuator_targets` (m);
    - `palm_pose`: position (m), cos and sin of yaw;
    - `cable_keypoints` (3 k, m): k points evenly along the cable, both ends included
      (`task_config={"keypoints": k}`, default 10), what a keypoint tracker on a camera
      image would report;
    - `goal_keypoints` (3 k, m), with `goal="shape"` only: the same points of the goal curve;
    privileged (dropped with `privileged=False`):
    - `fingertip_positions` (3 per finger, m), `fingertip_forces` (3 per finger, N);
    - `held_particles`: particles each fingertip holds;
    - `cable_particles` (3 per particle, m): every particle, from one end to the other.

    ## Rewards
    SoftGym's measures. `goal="straight"` (RopeFlatten): the end-to-end distance `e` (m)
    and the normalised performance `(e - e0) / (L - e0)` (`e0` after the reset, `L` the
    cable's length): 0 at the start, 1 straight. `goal="shape"` (RopeConfiguration): the
    mean distance `p` (m) of the particles to the goal curve's (the nearer of the two
    end-to-end pairings), normalised `(p - p0) / (0 - p0)`. Per step: `10 *` the change of
    the normalised performance, `- 1.0 * g` while no fingertip holds the cable, `g` the
    distance (m) from the nearer end of the cable to its nearest fingertip, `- 0.01 |a|^2`;
    `+ 10` on success. A physics error gives 0.

    ## Starting State
    `start="loose"` (default): an S (two opposite arcs), a hook (a straight part and an arc
    of 0.8 pi to 1.2 pi rad at one end) or a U (two arms and a half circle of 22 to 35 mm
    radius), one third each, with three random low-frequency bends on top, at a random yaw,
    its centroid within 20 mm of the origin; `start="s"`, `"hook"` or `"u"` draws only that
    shape. `start="loop"`: an alpha loop (one self-crossing, the later strand laid over
    the earlier), a harder level whose straightening needs a lift; it is reported, not
    targeted. Length, mass per length (0.015 to 0.03 kg/m), stretch (5e-8 to 2e-7 m/N) and
    bending (0.3 to 3 m/N) compliance and friction with the table (static 0.4 to 0.6) and
    the fingertips (0.8 to 1.0; kinetic 0.85 of static) are drawn per episode; the cable
    has no memory of its shape and slowly springs back toward straight against the table
    friction. With `goal="shape"` the goal is another loose shape drawn the same way. The
    palm over the origin with the fingertips at mid stroke 15 mm above the table, spread
    on a 35 mm ring. `reset` returns an empty info.

    ## Episode End
    Terminated with `info["is_success"]` when the normalised performance is at least 0.8
    and no fingertip holds the cable (arranged and let go). Truncated at the time limit
    (also when that step terminates): 843 steps (42 s), 1.5 times what the scripted
    straightening needs (the slowest success of 100 seeds, 562 steps; 193 on average). A physics
    error (non-finite cable or
    body state, a body escaping) truncates the episode with zero reward and
    `info["physics_error"]`. The info also has `normalized_performance`, `end_to_end` (m),
    `goal_error` (m: `L - e` for `straight`, the mean particle distance to the goal for
    `shape`), `held` (particles held), `pinched` (held between two fingertips),
    `released`, `max_stretch` and `crossings` (self-crossings seen from above).

    ## Arguments
    - `hand` (default `"paper-9"`): preset name, TOML path or `HandSpec`.
    - `control` (default `"actuators"`) and `action_mode` (default `"absolute"`): see Action
      Space; `wrist_yaw` (default `False`).
    - `privileged` (default `True`): include the privileged observation terms.
    - `start` (default `"loose"`): `"loose"`, `"s"`, `"hook"`, `"u"` or `"loop"`.
    - `goal` (default `"straight"`): `"straight"` or `"shape"`.
    - `max_episode_steps` (default `None`: 843).
    - `task_config` (default `None`): a dict that overrides any field of the task's config,
      `deltahands.tasks.default_config("cable")` (reward weights, the cable's
      randomisation ranges, its particles, radius, substeps and pinch model, keypoints,
      the success threshold, physics), for example `{"ranges": {"length": [0.2, 0.2]}}`;
      an unknown field or a bad value raises `ConfigError` naming it.
    - `num_threads` (single env: 1; vector env: all cores), `render_mode` (None or
      `"rgb_array"`).
    Unknown arguments raise `UnknownArgumentError` (an `ArgumentError` and a `TypeError`). The
    vector env also takes `num_envs` and `autoreset_mode` (`gymnasium.vector.AutoresetMode` or
    its string value; default next-step, as Gymnasium 1.x's own vector envs). The state API,
    pickling and Gymnasium's autoreset modes are described in `docs/other-libraries.md`.

    The scripted reference policy (`deltahands.policies.CableScriptedPolicy`, privileged
    observations) is described, with its success rates, in `docs/cable.md`.

    ## Version History
    - v0, 2026-12-21: first version.
"""
DOC += VERSION_HISTORY_SHARED


def _metrics(infos):
    p = np.array([i["normalized_performance"] for i in infos])
    e = np.array([i["end_to_end"] for i in infos])
    return {
        "normalized_performance": float(p.mean()),
        "end_to_end": float(e.mean()),
        "half_way_rate": float(np.mean(p >= 0.5)),
    }


def _summary(m):
    return {
        "final_normalized_performance": m["normalized_performance"],
        "final_end_to_end": m["end_to_end"],
        "half_way_rate": m["half_way_rate"],
    }


def _describe(s):
    return (
        f"final normalised performance: {s['final_normalized_performance']:.2f} (end to end "
        f"{1000 * s['final_end_to_end']:.0f} mm); at least 0.5 in {100 * s['half_way_rate']:.0f}% of episodes"
    )


def _held(venv, obs, info):
    """The cable held by a fingertip (`info["held"]` > 0)."""
    return np.asarray(info["held"]).astype(float) > 0


TASK = TaskEntry(
    name="cable",
    id="DeltaHands/CableArrange-v0",
    module=__name__,
    single="CableArrangeEnv",
    vector="CableArrangeVectorEnv",
    arguments=("wrist_yaw", "start", "goal"),
    train_config="cable_arrange.yaml",
    metrics=_metrics,
    curve=Curve("normalized_performance", "normalised performance", "final normalised performance", 1.0, "", 2),
    summary=_summary,
    describe=_describe,
    useful_state=("cable held by a fingertip (info['held'] > 0)", _held),
)
CAMERA = dict(eye=(0.0, -0.36, 0.24), target=(0.0, 0.0, 0.0), fov_deg=42.0)


class CableArrangeEnv(DeltaHandsEnv):
    __doc__ = "Cable arrangement, one world (the batch with one env)." + DOC
    TASK = TASK
    _camera = CAMERA


class CableArrangeVectorEnv(DeltaHandsVectorEnv):
    __doc__ = "Cable arrangement, many worlds stepped in parallel in Rust." + DOC
    TASK = TASK
    _camera = CAMERA

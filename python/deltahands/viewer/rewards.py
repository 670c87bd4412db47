"""A step's reward split into the terms each task's Rust `score` adds up (docs/cube.md,
cap.md, cloth.md, cable.md give the formulas), for the viewer's live panel.

The terms are recomputed here from the task's config, the step's info, the action and the
task state before the step; whatever the info does not carry (the cap's fingertip gap and
actuator travel, the cloth's and cable's reach distance) is the remainder ``reward - sum``,
named for what it holds, so the terms always add up to the env's reward exactly.
"""

from __future__ import annotations

import math

import numpy as np


def _cube(cfg, before, info, a2):
    rw = cfg["reward"]
    d, e = float(info["goal_distance"]), float(info["yaw_error"])
    within = d < cfg["success_position"] and e < cfg["success_yaw"]
    return {
        "position": rw["position"] / (1.0 + d / 0.01),
        "yaw": rw["yaw"] / (1.0 + e / 0.1),
        "within": rw["within"] if within else 0.0,
        # The bonus is paid on the step the hold count reaches hold_steps, the first step
        # of a success streak.
        "success": rw["success"] if info["is_success"] and not before.get("was_success", False) else 0.0,
        "drop": -rw["drop"] if info["dropped"] else 0.0,
    }, None


def _cap(cfg, before, info, a2):
    rw = cfg["reward"]
    dtheta = 2 * math.pi * (float(info["turns"]) - float(before["turns"]))
    t = {"rotation": rw["rotation"] * float(np.clip(dtheta, -rw["clip"], rw["clip"]))}
    if cfg["remove"] and before.get("released", False):
        t["lift"] = rw["lift"] * float(
            np.clip(float(info["lift"]) - float(before["lift"]), -rw["lift_clip"], rw["lift_clip"])
        )
    t["success"] = rw["success"] if info["is_success"] else 0.0
    t["fall"] = -rw["fall"] if info.get("bottle_fallen") else 0.0
    return t, "proximity + energy"


def _fold(cfg, before, info, a2, weight):
    rw = cfg["reward"]
    return {
        weight: rw[weight] * (float(info["normalized_performance"]) - float(before["normalized_performance"])),
        "success": rw["success"] if info["is_success"] else 0.0,
    }, "reach"


_TERMS = {
    "cube": _cube,
    "cap": _cap,
    "cloth": lambda cfg, b, i, a2: _fold(cfg, b, i, a2, "fold"),
    "cable": lambda cfg, b, i, a2: _fold(cfg, b, i, a2, "progress"),
}


def before_step(task: str, task_state: dict, last_info: dict | None) -> dict:
    """What the terms need from before a step: the task state's progress values and
    whether the last step was a success."""
    keep = {k: task_state[k] for k in ("turns", "lift", "normalized_performance") if k in task_state}
    if task == "cap":
        keep["turns"] = float(task_state["turns"])
        keep["released"] = bool(last_info and last_info.get("cap_released"))
    keep["was_success"] = bool(last_info and last_info.get("is_success"))
    return keep


def terms(task: str, cfg: dict, before: dict, info: dict, action, reward: float) -> dict[str, float]:
    """The reward terms of one step (their sum is `reward`). A physics error's step has
    reward 0 and no terms."""
    if info.get("physics_error"):
        return {"physics error": float(reward)}
    a = np.clip(np.asarray(action, np.float32), -1, 1).astype(np.float64)
    a2 = float(a @ a)
    fn = _TERMS.get(task)
    if fn is None:  # a task this module does not know: the total alone
        return {"reward": float(reward)}
    out, rest = fn(cfg, before, info, a2)
    out["action"] = -cfg["action_penalty"] * a2
    remainder = float(reward) - sum(out.values())
    if rest is not None:
        out[rest] = remainder
    elif abs(remainder) > 1e-4:
        out["other"] = remainder
    return out

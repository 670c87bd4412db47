"""The objectives of a hand design, each computed by the code of an existing command.

- ``actuators`` (minimise): the number of actuators, ``hand.num_actuators``.
- ``force_closure_rate`` (maximise): the force closures per sample, averaged over the
  12 YCB objects at friction 0.5: ``deltahands grasp`` (``grasp.evaluate`` per object,
  the command's defaults: 4 mm actuator draws).
- ``mean_q`` (maximise): the mean ``Q_LRW`` of those force-closure grasps, all objects
  pooled (0 without any).
- ``workspace_volume`` (maximise, cm^3): the box of the hand's fingertip workspace along
  x, y and z, the one ``deltahands workspace`` prints (``workspace.hand_extents``, 41
  samples per actuator).
- ``finger_workspace_volume`` (maximise, cm^3): the mean of the fingers' own workspace
  boxes (finger frames), from the same call.
- ``normal_force`` (maximise, N): the average normal force of a 5 mm push over the
  paper's 5 x 5 x 5 actuation grid, ``deltahands characterize forces``'s "normal average"
  (``_native.force_profile``), averaged over the fingers.

The two grasp objectives come from one run of the sampler; ``grasp_objectives(cells)``
turns the cells of a ``deltahands grasp --json`` file into the same two numbers, which is
how a design's figures are re-checked.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from .. import _native, grasp
from ..errors import UnknownNameError
from ..workspace import hand_extents

#: ``deltahands grasp``'s default actuator draw, written as the command computes it.
ACTUATOR_RANGE = 4.0 * 1e-3
WORKSPACE_RESOLUTION = 41  # ``deltahands workspace``'s default
FORCE_GRID = 5  # ``deltahands characterize forces``'s default, the paper's grid


@dataclass(frozen=True)
class Objective:
    name: str
    direction: str  # "minimize" or "maximize"
    unit: str
    label: str
    needs: str  # which computation provides it: count, grasp, workspace, force


OBJECTIVES = {
    o.name: o
    for o in (
        Objective("actuators", "minimize", "", "actuators", "count"),
        Objective("force_closure_rate", "maximize", "", "force-closure rate (12 YCB, mu 0.5)", "grasp"),
        Objective("mean_q", "maximize", "", "mean Q_LRW of the force closures", "grasp"),
        Objective("workspace_volume", "maximize", "cm^3", "hand workspace box (cm^3)", "workspace"),
        Objective("finger_workspace_volume", "maximize", "cm^3", "mean finger workspace box (cm^3)", "workspace"),
        Objective("normal_force", "maximize", "N", "average normal force, 5 mm push (N)", "force"),
    )
}


def check_objectives(names) -> list[str]:
    out = []
    for i, n in enumerate(names):
        if n not in OBJECTIVES:
            raise UnknownNameError(f"space.objectives[{i}]: unknown objective `{n}`; allowed: {', '.join(OBJECTIVES)}")
        if n in out:
            raise UnknownNameError(f"space.objectives[{i}]: objective `{n}` is listed twice")
        out.append(n)
    return out


def grasp_cells(hand, samples: int, seed: int) -> list[dict]:
    """One ``deltahands grasp`` column: the hand on every object, the command's defaults."""
    return [grasp.evaluate(hand, o, samples, seed, actuator_range=ACTUATOR_RANGE) for o in grasp.objects()]


def grasp_objectives(cells: list[dict]) -> dict:
    """Force-closure rate (mean over objects) and the pooled mean Q of the closures."""
    rate = float(np.mean([c["force_closures"] / c["samples"] for c in cells]))
    n = sum(c["force_closures"] for c in cells)
    q = sum(c["force_closures"] * c["mean_q"] for c in cells if c["force_closures"]) / n if n else 0.0
    return {"force_closure_rate": rate, "mean_q": float(q)}


def workspace_objectives(hand) -> dict:
    ext = hand_extents(hand, WORKSPACE_RESOLUTION)
    return {
        "workspace_volume": float(np.prod(ext["hand"]) * 1e-3),  # mm^3 to cm^3
        "finger_workspace_volume": float(np.mean(np.prod(ext["finger"], axis=1)) * 1e-3),
    }


@functools.lru_cache(maxsize=256)
def finger_normal_force(base_radius: float, ee_radius: float, link_length: float, stroke: float) -> float:
    """``deltahands characterize forces``'s "normal average" of one finger geometry, N."""
    prof = _native.force_profile(base_radius, ee_radius, link_length, stroke, grid=FORCE_GRID)
    normal = prof["directions"].index("normal")
    return float(prof["force"][prof["direction"] == normal].mean())


def normal_force(hand) -> float:
    geos = [hand.geometry(k) for k in range(hand.num_fingers)]
    return float(
        np.mean([finger_normal_force(g["base_radius"], g["ee_radius"], g["link_length"], g["stroke"]) for g in geos])
    )


def evaluate(hand, names, samples: int, seed: int) -> tuple[dict, dict]:
    """The named objectives of a hand: ``(values, details)``; details hold the grasp
    cells (per object) and the seconds each computation took."""
    needs = {OBJECTIVES[n].needs for n in names}
    values: dict = {"actuators": float(hand.num_actuators)}
    details: dict = {"seconds": {}}
    if "grasp" in needs:
        t = time.perf_counter()
        cells = grasp_cells(hand, samples, seed)
        values.update(grasp_objectives(cells))
        details["grasp"] = [{k: c[k] for k in ("object", "samples", "force_closures", "mean_q")} for c in cells]
        details["seconds"]["grasp"] = time.perf_counter() - t
    if "workspace" in needs:
        t = time.perf_counter()
        values.update(workspace_objectives(hand))
        details["seconds"]["workspace"] = time.perf_counter() - t
    if "force" in needs:
        t = time.perf_counter()
        values["normal_force"] = normal_force(hand)
        details["seconds"]["force"] = time.perf_counter() - t
    return {n: values[n] for n in names}, details


def dominates(a: dict, b: dict, names) -> bool:
    """Whether objective values ``a`` Pareto-dominate ``b``: none worse, one better."""
    better = False
    for n in names:
        sign = -1.0 if OBJECTIVES[n].direction == "minimize" else 1.0
        da, db = sign * a[n], sign * b[n]
        if da < db:
            return False
        better |= da > db
    return better

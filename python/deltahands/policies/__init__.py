"""Scripted reference policies: baselines, teachers for demonstrations, and proof that the
goals are reachable. One module per task, named after it (``deltahands.policies.<task>``),
each with its policy class (``SCRIPTED``), ``hold(env)`` (the throughput bench's holding
actions) and an ``evaluate_<task>_scripted`` helper.

``CapScriptedPolicy`` turns a screw cap by a gait: close the fingers on the cap, twist the
grasp ring, open, turn the ring back, and again; each phase ends when the actuators have
reached their targets (non-privileged observations only).

``ClothScriptedPolicy`` folds a cloth in half: two fingertip pairs pinch the corners of the
moving edge, the wrist carries them round the fold line and places them, the pairs open.

``CableScriptedPolicy`` straightens a cable: a fingertip pair pinches it near an end, lifts
it and carries it to its place on a straight line, then the other end, and again.

``CubeScriptedPolicy`` moves the pinch grasp itself: it keeps the four contact points on a
squeezed ring around the cube and shifts and turns that ring toward the goal with an
integral controller on the cube's position and yaw error (privileged observations), through
hand IK and the projection `P` into actuator commands (`control="actuators"`).
"""

from __future__ import annotations

import importlib

from .cable import CableScriptedPolicy, evaluate_cable_scripted
from .cap import CapScriptedPolicy, evaluate_cap_scripted
from .cloth import ClothScriptedPolicy, evaluate_cloth_scripted
from .cube import CubeScriptedPolicy, evaluate_cube_scripted


def module(task: str):
    """The policy module of a task (short name, id or id name; `deltahands.tasks.get`)."""
    from .. import tasks

    name = tasks.get(task).native_name
    return importlib.import_module(f"{__name__}.{name}")


def scripted(task: str) -> type:
    """The scripted policy class of a task."""
    return module(task).SCRIPTED


def qualified_name(task: str) -> str:
    """``deltahands.policies:Class`` of a task's scripted policy (dataset metadata; every
    policy class is exported here)."""
    return f"{__name__}:{scripted(task).__name__}"


def hold(task: str, env):
    """The throughput bench's holding actions of a task: ``(obs) -> actions`` for the
    vector env `env`, the object held as in the physics-only ceiling's scene."""
    return module(task).hold(env)


__all__ = [
    "module",
    "scripted",
    "qualified_name",
    "hold",
    "CubeScriptedPolicy",
    "evaluate_cube_scripted",
    "CapScriptedPolicy",
    "evaluate_cap_scripted",
    "ClothScriptedPolicy",
    "evaluate_cloth_scripted",
    "CableScriptedPolicy",
    "evaluate_cable_scripted",
]

"""Gymnasium environments of DeltaHands, one module per task (``deltahands.envs.<name>``,
named after its Rust task), registered on import of `deltahands` through the registry
(`deltahands.tasks`)."""

from __future__ import annotations

import importlib

from .. import _native
from .state import get_state, set_state


def task_modules() -> list:
    """The module of every task of the Rust registry, in its order (the docs' order)."""
    out = []
    for t in _native.tasks():
        try:
            out.append(importlib.import_module(f"{__name__}.{t['name']}"))
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{t['name']}":
                raise
            raise ImportError(
                f"the Rust task {t['name']!r} has no Python module deltahands/envs/{t['name']}.py "
                "(docs/adding-a-task.md)"
            ) from None
    return out


def __getattr__(name):
    if name == "ENV_IDS":
        return [m.TASK.id for m in task_modules()]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["get_state", "set_state", "task_modules", "ENV_IDS"]

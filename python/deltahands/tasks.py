"""The one registry of tasks that everything else reads: the Gymnasium registration, the
trainer, the command line, the throughput bench, the benchmark harness and its report.

A task's Python module (``deltahands/envs/<task>.py``) defines its env classes and one
:class:`TaskEntry` named ``TASK``: its names, its env arguments, its shipped training
config, its scripted policy, its metrics and its plot settings. Adding a task is that
module, its Rust module, and one line in each registry (:data:`MODULES` here, ``TASKS`` in
``crates/deltahands-sim/src/tasks/registry.rs``).

Examples:
    >>> import deltahands as dh
    >>> [t.name for t in dh.tasks.entries()]
    ['cube', 'cap', 'cloth', 'cable']
    >>> dh.tasks.default_config("cloth")["reward"]["fold"]
    10.0
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable

from . import _native
from .errors import UnknownNameError

#: The modules that define the shipped tasks, in the order the docs list them.
MODULES = ("deltahands.envs.cube", "deltahands.envs.cap", "deltahands.envs.cloth", "deltahands.envs.cable")

#: Env arguments every task takes (besides ``hand``, ``task_config``, ``num_threads``,
#: ``render_mode``): top-level fields of the common config.
COMMON_ARGUMENTS = ("control", "action_mode", "privileged", "max_episode_steps")


@dataclass(frozen=True)
class Curve:
    """A task's learning-curve metric and how it is shown."""

    #: Its key in the task's metrics (the first key the metrics function returns).
    key: str
    #: Short name (report tables) and axis label (plots).
    name: str
    label: str
    #: Factor from the SI value to the unit shown, the unit, and the digits printed.
    scale: float = 1.0
    unit: str = ""
    digits: int = 2


@dataclass(frozen=True)
class TaskEntry:
    """What the rest of the package needs to know of a task."""

    #: Short name (``deltahands train --task NAME``, suites, results folders).
    name: str
    #: Gymnasium id.
    id: str
    #: Module with the env classes, and their names.
    module: str
    single: str
    vector: str
    #: The task's own env arguments (top-level fields of its config), in signature order.
    arguments: tuple[str, ...]
    #: The shipped PPO config (a file in ``deltahands/configs``).
    train_config: str
    #: ``module:Class`` of the scripted reference policy.
    scripted_policy: str
    #: Final infos of evaluation episodes -> the task's metrics; the first key is the
    #: learning curve's metric.
    metrics: Callable[[list[dict]], dict]
    curve: Curve
    #: Metrics -> the keys that ``summary.json`` adds.
    summary: Callable[[dict], dict]
    #: A summary -> one line the command line prints after training.
    describe: Callable[[dict], str]
    #: The benchmark's training-free measure: what counts as a useful contact state and its
    #: test ``(vector env, observations, info) -> bool per env``.
    useful_state: tuple[str, Callable] | None = None
    #: The throughput bench's "holding" actions: ``(vector env) -> (obs -> actions)``, the
    #: object held as in the physics-only ceiling's scene.
    hold: Callable | None = None
    #: The native task this entry runs (its name in the Rust registry); the entry's name
    #: unless a Python entry reuses another task's physics.
    native: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        """The id's name without version (``CubeReposition``): a row name in reports."""
        return self.id.split("/")[-1].rsplit("-v", 1)[0]

    @property
    def env_name(self) -> str:
        """The id's name (``CubeReposition-v0``)."""
        return self.id.split("/")[-1]

    @property
    def native_name(self) -> str:
        return self.native or self.name

    def default_config(self) -> dict:
        """The task's default config (flat, every field), from Rust."""
        return _native.default_config(self.native_name)

    def defaults(self) -> dict:
        """The env arguments and their defaults, from the Rust defaults."""
        cfg = self.default_config()
        out = {"hand": _default_hand(self.native_name)}
        out.update({k: cfg[k] for k in COMMON_ARGUMENTS + self.arguments})
        out["task_config"] = None
        return out

    def time_limit(self, **arguments) -> int:
        """The default time limit in env steps of the level the arguments set."""
        return _native.time_limit(self.native_name, arguments=arguments or None)

    def level_time_limit(self, env_kwargs: dict) -> int:
        """The default time limit of the level that env arguments choose (the task's own
        arguments among them; the others are ignored)."""
        return self.time_limit(**{k: env_kwargs[k] for k in self.arguments if k in env_kwargs})

    def classes(self):
        """The single and the vector env class."""
        m = importlib.import_module(self.module)
        return getattr(m, self.single), getattr(m, self.vector)

    def policy(self):
        """The scripted policy's class."""
        mod, cls = self.scripted_policy.split(":")
        return getattr(importlib.import_module(mod), cls)


_REGISTRY: dict[str, TaskEntry] = {}
_LOADED = False


def _default_hand(native: str) -> str:
    return next(t["default_hand"] for t in _native.tasks() if t["name"] == native)


def _load():
    global _LOADED
    if not _LOADED:
        _LOADED = True
        for m in MODULES:
            register(importlib.import_module(m).TASK)


def register(entry: TaskEntry) -> TaskEntry:
    """Add a task (and register its Gymnasium id if gymnasium is imported)."""
    if entry.name in _REGISTRY and _REGISTRY[entry.name] != entry:
        raise ValueError(f"task {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry
    from .envs import register_env

    register_env(entry)
    return entry


def unregister(name: str) -> None:
    """Remove a task registered with :func:`register` (tests of fake tasks)."""
    import gymnasium as gym

    e = _REGISTRY.pop(name)
    gym.registry.pop(e.id, None)


def entries() -> list[TaskEntry]:
    """Every registered task."""
    _load()
    return list(_REGISTRY.values())


def names() -> list[str]:
    return [e.name for e in entries()]


def get(name: str) -> TaskEntry:
    """The task with short name, Gymnasium id or id name `name`."""
    for e in entries():
        if name in (e.name, e.id, e.env_name):
            return e
    raise UnknownNameError(f"unknown task {name!r}; allowed: {', '.join(names())}")


def default_config(name: str) -> dict:
    """The default config of task `name` (a dict of every field, SI units; see the task's
    docstring). Pass a partial copy as ``task_config=`` to an env to change fields."""
    return get(name).default_config()


def resolve_config(name: str, task_config: dict | None = None, hand=None, **arguments) -> dict:
    """The validated config that an env of task `name` with these arguments would use."""
    from .hands import resolve_hand

    h = None if hand is None else resolve_hand(hand)
    return _native.resolve_config(get(name).native_name, h, arguments or None, task_config)


__all__ = ["TaskEntry", "Curve", "entries", "names", "get", "register", "unregister", "default_config", "resolve_config", "MODULES", "COMMON_ARGUMENTS"]


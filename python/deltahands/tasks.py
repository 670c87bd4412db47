"""The one registry of tasks that everything else reads: the Gymnasium registration, the
trainer, the command line, the throughput bench, the benchmark harness and its report.

The list of tasks is Rust's (``TASKS`` in ``crates/deltahands-sim/src/tasks/registry.rs``):
for each name there, the task's Python module ``deltahands.envs.<name>`` defines its env
classes and one :class:`TaskEntry` named ``TASK`` (its names, its env arguments, its shipped
training config, its metrics and its plot settings). Adding a task is its Rust module, its
line in the Rust registry, and that Python module; nothing here lists the tasks again.

Examples:
    >>> import deltahands as dh
    >>> [t.name for t in dh.tasks.entries()]
    ['cube', 'cap', 'cloth', 'cable']
    >>> dh.tasks.default_config("cloth")["reward"]["fold"]
    10.0
"""

from __future__ import annotations

from . import _native
from .envs import task_modules
from .envs.entry import COMMON_ARGUMENTS, Curve, TaskEntry, register_env
from .errors import UnknownNameError

_REGISTRY: dict[str, TaskEntry] = {}
_LOADED = False


def _load():
    global _LOADED
    if not _LOADED:
        _LOADED = True
        for m in task_modules():
            register(m.TASK)


def register(entry: TaskEntry) -> TaskEntry:
    """Add a task and register its Gymnasium id (tests of fake tasks; the shipped tasks are
    found from the Rust registry)."""
    if entry.name in _REGISTRY and _REGISTRY[entry.name] != entry:
        raise ValueError(f"task {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry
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


__all__ = [
    "TaskEntry",
    "Curve",
    "entries",
    "names",
    "get",
    "register",
    "unregister",
    "default_config",
    "resolve_config",
    "COMMON_ARGUMENTS",
]
